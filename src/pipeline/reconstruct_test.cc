// The whole scan against the simulated rig's truth: simulate a session to disk, reconstruct it, and hold the
// figures to the targets of docs/results.md. Rig defaults: camera 1280x1024, projector 1024x768, baseline 200 mm,
// noise 1 % of full scale, ambient 10 %.
#include "pipeline/reconstruct.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "geometry/calibration.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/test_util.h"

namespace stria {
namespace {

using testing::HasSubstr;

struct SceneCase {
  const char* scene;
  bool columns_only;
  double min_coverage;         // decoded lit / lit
  double max_uv_rms_px;        // each axis, projector px
  double max_gross_error_rate; // share of decoded pixels > 1 px off
  double max_depth_rms_mm;     // triangulated Z against truth Z
  double max_surface_rms_mm;   // each analytic surface: RMS distance of its points to the true surface
};

std::string Name(const testing::TestParamInfo<SceneCase>& info) {
  return std::string(info.param.scene) + (info.param.columns_only ? "_columns_only" : "");
}

class ReconstructSceneTest : public testing::TestWithParam<SceneCase> {};

TEST_P(ReconstructSceneTest, MeetsTargetsAgainstTruth) {
  const SceneCase& c = GetParam();
  const std::string folder = MakeTestFolder();
  SimRigOptions rig;
  rig.scene.name = c.scene;
  GrayCodeOptions code;
  code.projector_width = rig.rig.projector.width;
  code.projector_height = rig.rig.projector.height;
  code.rows = !c.columns_only;
  SimulateSession(rig, ToSpec(code), folder + "/session");

  const ReconstructSummary summary = Reconstruct(folder + "/session", folder + "/out");
  std::printf("%s\n", summary.BriefReport().c_str());
  ASSERT_TRUE(summary.has_truth);
  const Evaluation& e = summary.evaluation;
  EXPECT_GE(e.coverage, c.min_coverage);
  EXPECT_LE(e.u_rms_px, c.max_uv_rms_px);
  if (!c.columns_only) {
    EXPECT_LE(e.v_rms_px, c.max_uv_rms_px);
  } else {
    EXPECT_TRUE(std::isnan(e.v_rms_px));
  }
  EXPECT_LE(e.gross_error_rate, c.max_gross_error_rate);
  EXPECT_LE(e.depth_rms_mm, c.max_depth_rms_mm);
  for (const SurfaceEvaluation& s : e.surfaces) {
    EXPECT_LE(s.truth_rms_mm, c.max_surface_rms_mm) << "surface " << s.surface_id << " (" << s.kind << ")";
  }
}

// The plane's figures are the targets (coverage >= 99 %, u and v RMS <= 0.1 px, gross errors <= 0.1 %,
// plane RMS <= 0.15 mm); the V-groove and the box meet them too. The sphere's limbs and the step's risers are
// seen at grazing angles, where a camera pixel spans several projector columns and the stripe edges that the
// sub-pixel step needs run closer than a pixel: their bounds are looser. docs/results.md lists what was measured.
INSTANTIATE_TEST_SUITE_P(Scenes, ReconstructSceneTest,
                         testing::Values(SceneCase{"plane", false, 0.99, 0.1, 0.001, 0.15, 0.15},
                                         SceneCase{"plane", true, 0.99, 0.1, 0.001, 0.15, 0.15},
                                         SceneCase{"vgroove", false, 0.99, 0.1, 0.001, 0.15, 0.15},
                                         SceneCase{"box", false, 0.99, 0.1, 0.001, 0.15, 0.15},
                                         SceneCase{"sphere", false, 0.99, 0.15, 0.001, 0.2, 0.2},
                                         SceneCase{"step", false, 0.99, 0.1, 0.002, 0.1, 0.1}),
                         Name);

TEST(ReconstructTest, BunnyIsReported) {
  if (!std::filesystem::exists("/usr/share/glmark2/models/bunny.obj")) {
    GTEST_SKIP() << "the bunny comes with Debian's glmark2-data (apt-get install glmark2-data)";
  }
  const std::string folder = MakeTestFolder();
  SimRigOptions rig;
  rig.scene.name = "bunny";
  GrayCodeOptions code;
  code.projector_width = rig.rig.projector.width;
  code.projector_height = rig.rig.projector.height;
  SimulateSession(rig, ToSpec(code), folder + "/session");
  const ReconstructSummary summary = Reconstruct(folder + "/session", folder + "/out");
  std::printf("%s\n", summary.BriefReport().c_str());
  // The plane's targets hold here too since the renderer's edge pass (measured: u 0.034, v 0.020 px, 0.003 %).
  EXPECT_GE(summary.evaluation.coverage, 0.99);
  EXPECT_LE(summary.evaluation.u_rms_px, 0.1);
  EXPECT_LE(summary.evaluation.v_rms_px, 0.1);
  EXPECT_LE(summary.evaluation.gross_error_rate, 0.001);
  EXPECT_LE(summary.evaluation.depth_rms_mm, 0.1);
}

TEST(ReconstructTest, CalibrationOfAnotherCameraIsRefused) {
  const std::string folder = MakeTestFolder();
  SimRigOptions rig;
  GrayCodeOptions code;
  code.projector_width = rig.rig.projector.width;
  code.projector_height = rig.rig.projector.height;
  SimulateSession(rig, ToSpec(code), folder + "/session");
  RigCalibration other = rig.rig;
  other.camera.width = 640;
  other.camera.height = 480;
  WriteCalibration(folder + "/other.yaml", other);
  ReconstructOptions options;
  options.calibration_path = folder + "/other.yaml";
  try {
    Reconstruct(folder + "/session", folder + "/out", options);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("other.yaml"));
    EXPECT_THAT(e.what(), HasSubstr("640x480 camera but the session's frames are 1280x1024"));
  }
}

}  // namespace
}  // namespace stria
