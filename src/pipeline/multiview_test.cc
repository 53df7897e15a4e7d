// A multi-view turntable session reconstructed view by view: each view's depth map against that view's truth
// (ground_truth/view_<k>/). The rig is the half-size one (pixels twice as large as reconstruct_test.cc's) and the
// views include the turntable's plate at grazing angles, so the bounds sit above the foundation's box targets:
// measured per view (views at 20, 140, 260 deg): coverage 98.00-98.25 %, gross errors 0.091-0.112 %, depth RMS
// 0.142-0.186 mm.
#include <cstdio>
#include <string>

#include <gtest/gtest.h>

#include "pattern/gray_code.h"
#include "pipeline/reconstruct.h"
#include "sim/turntable.h"
#include "util/test_util.h"

namespace stria {
namespace {

TEST(MultiViewReconstruct, EveryViewMatchesItsOwnTruth) {
  const std::string folder = MakeTestFolder();
  SimRigOptions rig;
  rig.rig = ScaledSimCalibration(0.5);  // 640x512 camera, 512x384 projector
  rig.scene.name = "box";
  rig.scene.size_mm = 80;
  GrayCodeOptions code;
  code.projector_width = rig.rig.projector.width;
  code.projector_height = rig.rig.projector.height;
  TurntableSimOptions turntable;
  turntable.views = 3;
  turntable.first_deg = 20;  // no face seen edge-on
  SimulateTurntableSession(rig, turntable, ToSpec(code), folder + "/session");
  for (int k = 0; k < turntable.views; ++k) {
    ReconstructOptions options;
    options.view = k;
    options.write_previews = false;
    const ReconstructSummary summary =
        Reconstruct(folder + "/session", folder + "/out/view_" + std::to_string(k), options);
    std::printf("%s\n", summary.BriefReport().c_str());
    ASSERT_TRUE(summary.has_truth);
    const Evaluation& e = summary.evaluation;
    // Another view's truth would put the depth off by tens of mm: these bounds also show the right truth is used.
    EXPECT_GE(e.coverage, 0.97) << "view " << k;
    EXPECT_LE(e.gross_error_rate, 0.002) << "view " << k;
    EXPECT_LE(e.depth_rms_mm, 0.3) << "view " << k;
  }
}

}  // namespace
}  // namespace stria
