// The fused model of a DECODED turntable scan against the truth: the simulated rig renders the Gray-code frames of
// the bunny (100 mm, 12 views, 1 % sensor noise) on a 0.4-scale rig (512x410 camera, 0.7 mm pixels at 500 mm),
// every view is decoded and triangulated, carved and fused (stria scan's path, FuseScan). Unlike
// src/fuse/fuse_test.cc (truth depth plus noise), the input has the decoder's errors: mixed pixels at depth
// edges, noise at grazing angles, wrong bits, and the plate seen along its surface (the camera is level with
// the turntable, so the plate rarely decodes).
#include "pipeline/fuse_scan.h"

#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "geometry/mesh.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "sim/turntable.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

class FuseScanTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    folder_ = new std::string((std::filesystem::temp_directory_path() / "stria_test_FuseScanTest").string());
    std::filesystem::remove_all(*folder_);
    MakeDirectories(*folder_);
    SimRigOptions rig;
    rig.rig = ScaledSimCalibration(0.4);
    rig.scene.name = "bunny";
    rig.scene.size_mm = 100;
    rig.photometry.supersampling = 1;  // the decoder's errors do not depend on it; 4 times faster
    GrayCodeOptions code;
    code.projector_width = rig.rig.projector.width;
    code.projector_height = rig.rig.projector.height;
    TurntableSimOptions turntable;
    turntable.views = 12;
    SimulateTurntableSession(rig, turntable, ToSpec(code), *folder_ + "/session");
  }
  static void TearDownTestSuite() {
    delete folder_;
    folder_ = nullptr;
  }
  static FuseScanOptions Options() {
    FuseScanOptions options;
    options.reconstruct.write_previews = false;
    options.fuse.skip_registration = true;  // known poses: registration has its own tests (src/fuse)
    // The error pictures have their own test (carve/error_map_test); under the sanitizers they are not drawn here.
    options.error_pictures = !kSanitizedBuild;
    // Under the sanitizers the model and the truth are sampled every 0.4 mm instead of 0.2 mm (a quarter of the
    // nearest-triangle queries, which dominate there); the means and shares asserted below do not depend on it.
    if (kSanitizedBuild) options.evaluation.sample_spacing_mm = 0.4;
    return options;
  }
  static std::string* folder_;
};

std::string* FuseScanTest::folder_ = nullptr;

// Measured (Release, docs/fusion.md "Volumetric diffusion of the fill"), with the defaults (fill diffusion, the
// genus-0 pass, no closing): Euler characteristic 2 (genus 0); observed parts: accuracy 0.136 mm, completeness
// 0.117 mm, F@0.25 0.899, unobserved completeness 1.78 mm; the measured surface alone 0.063 mm, the hole filling
// 0.88 mm. Before the diffusion (closing by 2 and the measured band by 1, no genus-0 pass): 0.296 / 0.184 mm,
// F 0.802, fill 1.14 mm. Earlier: -1318 without the support band (a slab over the whole plate).
TEST_F(FuseScanTest, DecodedBunnyIsOneClosedSurfaceWithoutThePlateSlab) {
  const FuseScanSummary summary = FuseScan(*folder_ + "/session", *folder_ + "/model", Options());
  std::printf("%s\n", summary.BriefReport().c_str());
  const MeshTopology& topology = summary.fuse.topology;
  std::printf("topology: %d component(s), Euler characteristic %lld\n", topology.components,
              static_cast<long long>(topology.euler_characteristic));
  EXPECT_TRUE(topology.watertight_manifold());
  EXPECT_EQ(topology.components, 1);
  EXPECT_EQ(topology.euler_characteristic, 2);  // a sphere's: no handle
  EXPECT_GT(summary.fuse.tsdf.unsupported, 0);  // the band above the plate was unseen around the bunny
  ASSERT_TRUE(summary.has_truth);
  const ModelMetrics& m = summary.metrics;
  std::printf("observed: accuracy %.4f mm, completeness %.4f mm, F %.4f; unobserved completeness %.3f mm\n",
              m.accuracy_observed.mean_mm, m.completeness_observed.mean_mm, m.fscore_observed,
              m.completeness_unobserved.mean_mm);
  std::printf("measured surface: accuracy %.4f mm; hole filling %.3f mm\n", summary.accuracy_measured.mean_mm,
              summary.accuracy_fill.mean_mm);
  EXPECT_GT(summary.fuse.tsdf.diffused_to_empty, 0);  // the diffusion moved the fill
  EXPECT_LT(m.accuracy_observed.mean_mm, 0.16);  // with the slab: 6.3 mm; before the diffusion 0.296 mm
  EXPECT_LT(m.completeness_observed.mean_mm, 0.135);  // before the diffusion 0.184 mm
  EXPECT_GT(m.fscore_observed, 0.88);                 // before the diffusion 0.802
  EXPECT_LT(m.completeness_unobserved.mean_mm, 1.9);  // the fill stays near the carve where nothing was seen
  EXPECT_LT(summary.accuracy_measured.mean_mm, 0.1);  // the accuracy, on the measured surface
  EXPECT_GT(summary.accuracy_fill.count, 0);
  EXPECT_LT(summary.accuracy_fill.mean_mm, 0.95);  // before the diffusion 1.14 mm
  // The genus-0 pass caps a few handles: a small change (measured 480 voxels of 8 M).
  EXPECT_LT(summary.fuse.tsdf.genus_zero_kept_inside, 5000);

  // Without the genus-0 pass the same scan has handles (tubes of seen-through voxels through unseen space, gaps
  // along the measured surface). Under the sanitizers this second fusion (the same code with one option changed)
  // is left out for CI's time budget.
  if (kSanitizedBuild) return;
  FuseScanOptions open = Options();
  open.evaluate = false;
  open.fuse.tsdf.genus_zero = false;
  const FuseScanSummary unclosed = FuseScan(*folder_ + "/session", *folder_ + "/model_handles", open);
  std::printf("without the genus-0 pass: Euler characteristic %lld\n",
              static_cast<long long>(unclosed.fuse.topology.euler_characteristic));
  EXPECT_TRUE(unclosed.fuse.topology.watertight_manifold());
  EXPECT_GT(topology.euler_characteristic, unclosed.fuse.topology.euler_characteristic);
}

}  // namespace
}  // namespace stria
