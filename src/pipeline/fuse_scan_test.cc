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
    return options;
  }
  static std::string* folder_;
};

std::string* FuseScanTest::folder_ = nullptr;

// Measured (Release, docs/fusion.md "Decoded views"): Euler characteristic 2 (genus 0); -12 without the closing
// of the measured band (TsdfOptions::fill_closing_observed_voxels), -18 before zero-weight pixels carved up to
// their depth (free_space_margin_mm) with a closing by 1, -1318 without the support band (a slab over the whole
// plate). Observed parts: accuracy 0.30 mm, completeness 0.18 mm, F@0.25 0.80; the measured surface alone
// 0.066 mm, the hole filling 1.14 mm.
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
  EXPECT_LT(m.accuracy_observed.mean_mm, 0.4);  // with the slab: 6.3 mm
  EXPECT_LT(m.completeness_observed.mean_mm, 0.25);
  EXPECT_GT(m.fscore_observed, 0.75);
  EXPECT_LT(summary.accuracy_measured.mean_mm, 0.1);  // the accuracy, on the measured surface
  EXPECT_GT(summary.accuracy_fill.count, 0);
  EXPECT_LT(summary.accuracy_fill.mean_mm, 2.0);

  // The closing of the measured band removes the last tunnels: without it the same scan has handles. Under the
  // sanitizers this second fusion (the same code with one option changed) is left out for CI's time budget.
  if (kSanitizedBuild) return;
  FuseScanOptions open = Options();
  open.evaluate = false;
  open.fuse.tsdf.fill_closing_observed_voxels = 0;
  const FuseScanSummary unclosed = FuseScan(*folder_ + "/session", *folder_ + "/model_unclosed", open);
  std::printf("without the measured band's closing: Euler characteristic %lld\n",
              static_cast<long long>(unclosed.fuse.topology.euler_characteristic));
  EXPECT_TRUE(unclosed.fuse.topology.watertight_manifold());
  EXPECT_GT(topology.euler_characteristic, unclosed.fuse.topology.euler_characteristic);
}

}  // namespace
}  // namespace stria
