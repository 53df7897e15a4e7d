// The carve of a simulated turntable scan against the truth: the bunny (100 mm) on a turntable, 12 views, a small
// rig (320x256 camera) and 2 mm voxels, through the whole path (simulate -> reconstruct each view -> carve);
// and the bad inputs: a session without a turntable axis, a view without points, an empty carve.
#include "pipeline/carve_scan.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "capture/session.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "sim/turntable.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

class CarveScanTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    folder_ = new std::string((std::filesystem::temp_directory_path() / "stria_test_CarveScanTest").string());
    std::filesystem::remove_all(*folder_);
    MakeDirectories(*folder_);
    SimRigOptions rig;
    rig.rig = ScaledSimCalibration(0.25);
    rig.scene.name = "bunny";
    rig.scene.size_mm = 100;
    rig.photometry.supersampling = kSanitizedBuild ? 1 : 2;  // 4x fewer rays under the sanitizers
    GrayCodeOptions code;
    code.projector_width = rig.rig.projector.width;
    code.projector_height = rig.rig.projector.height;
    TurntableSimOptions turntable;
    turntable.views = 12;
    turntable.empty_scene = "all";
    SimulateTurntableSession(rig, turntable, ToSpec(code), *folder_ + "/session");
  }
  static void TearDownTestSuite() {
    delete folder_;
    folder_ = nullptr;
  }
  static CarveScanOptions Options() {
    CarveScanOptions options;
    options.carve.voxel_mm = 2;
    options.reconstruct.write_previews = false;
    return options;
  }
  static std::string* folder_;
};

std::string* CarveScanTest::folder_ = nullptr;

TEST_F(CarveScanTest, BunnyCarveContainsTheTruth) {
  const std::string session = *folder_ + "/session";
  const CarveScanSummary summary = CarveScan(session, *folder_ + "/carve", Options());
  std::printf("%s\n", summary.BriefReport().c_str());
  ASSERT_TRUE(summary.has_truth);
  EXPECT_EQ(summary.views.size(), 12u);
  EXPECT_EQ(summary.metrics.samples_outside, 0);
  EXPECT_DOUBLE_EQ(summary.metrics.containment, 1.0);
  // Measured IoU 0.526 (docs/carving.md: the space under the bunny and in its concavities is hidden in every
  // view of a level turntable, and the top bulges); asserted with margin.
  EXPECT_GT(summary.metrics.iou, 0.48);
  EXPECT_TRUE(std::filesystem::is_regular_file(*folder_ + "/carve/carve.ply"));
  EXPECT_THAT(ReadFile(*folder_ + "/carve/report.json"), HasSubstr("\"containment\""));
  // The reconstruction folder, as a path, finds its session; the views are not reconstructed again.
  const CarveScanSummary again = CarveScan(session + "/reconstruction", *folder_ + "/carve2", Options());
  EXPECT_EQ(again.stats.unknown_voxels, summary.stats.unknown_voxels);
}

// The empty-scene capture (every pattern, the disc and the backdrop without the bunny): the views' pixels that
// match it carve their whole ray. The carve still contains the truth and is tighter than without it. With only
// the white frame of the empty scene the proof is weaker (an object surface as bright as the background passes):
// measured and reported, not asserted to contain.
TEST_F(CarveScanTest, EmptySceneCarvesBackgroundRays) {
  const std::string session = *folder_ + "/session";
  CarveScanOptions without = Options();
  without.use_empty_scene = false;
  const CarveScanSummary base = CarveScan(session, *folder_ + "/carve_no_empty", without);
  const CarveScanSummary with = CarveScan(session, *folder_ + "/carve_empty_all", Options());
  std::printf("without the empty scene: %s\nwith it (all frames): %s\n", base.BriefReport().c_str(),
              with.BriefReport().c_str());
  ASSERT_TRUE(with.has_truth);
  EXPECT_EQ(base.empty_scene_patterns, 0);
  EXPECT_GT(with.empty_scene_patterns, 2);
  EXPECT_GT(with.stats.background_pixels, 0);
  EXPECT_EQ(with.metrics.samples_outside, 0);
  EXPECT_DOUBLE_EQ(with.metrics.containment, 1.0);
  EXPECT_LE(with.stats.unknown_voxels, base.stats.unknown_voxels);
  EXPECT_GE(with.metrics.iou, base.metrics.iou);

  // The white frame alone: a copy of the session whose manifest keeps only the empty scene's pattern 0.
  const std::string white_only = *folder_ + "/session_white";
  std::filesystem::remove_all(white_only);
  std::filesystem::copy(session, white_only, std::filesystem::copy_options::recursive);
  SessionManifest manifest = ParseManifest(ReadFile(white_only + "/session.yaml"), "session.yaml");
  manifest.empty_scene.resize(1);
  ASSERT_EQ(manifest.empty_scene[0].pattern, 0);
  WriteFileAtomic(white_only + "/session.yaml", ManifestToYaml(manifest));
  const CarveScanSummary white = CarveScan(white_only, *folder_ + "/carve_empty_white", Options());
  std::printf("with the white frame only: %s\n", white.BriefReport().c_str());
  EXPECT_EQ(white.empty_scene_patterns, 1);
  EXPECT_GE(white.stats.background_pixels, with.stats.background_pixels);
}

// Shadow carving (docs/carving.md, *Shadow carving*): the views' projector-shadow pixels (dark under the white
// frame, undecoded) carve the carve voxels the projector would light. The carve must still contain the whole true
// surface, and can only shrink.
TEST_F(CarveScanTest, ShadowCarvingKeepsTheTruth) {
  const std::string session = *folder_ + "/session";
  CarveScanOptions without = Options();
  without.use_empty_scene = false;
  CarveScanOptions with = without;
  with.carve.shadow_carving = true;
  const CarveScanSummary base = CarveScan(session, *folder_ + "/carve_no_shadow", without);
  const CarveScanSummary shadow = CarveScan(session, *folder_ + "/carve_shadow", with);
  std::printf("without shadow carving: %s\nwith it: %s\n", base.BriefReport().c_str(), shadow.BriefReport().c_str());
  ASSERT_TRUE(shadow.has_truth);
  EXPECT_GT(shadow.stats.shadow_pixels, 0);
  EXPECT_GT(shadow.stats.shadow_carving_pixels, 0);
  EXPECT_EQ(shadow.metrics.samples_outside, 0);
  EXPECT_DOUBLE_EQ(shadow.metrics.containment, 1.0);
  EXPECT_LE(shadow.stats.unknown_voxels, base.stats.unknown_voxels);
  EXPECT_GE(shadow.metrics.iou, base.metrics.iou);
  EXPECT_THAT(ReadFile(*folder_ + "/carve_shadow/report.json"), HasSubstr("\"shadow_pixels\""));
}

TEST_F(CarveScanTest, ViewWithoutPointsIsLeftOut) {
  const std::string session = *folder_ + "/session";
  CarveScanOptions options = Options();
  options.reconstruction = *folder_ + "/blank_reconstruction";
  std::filesystem::remove_all(options.reconstruction);
  CarveScan(session, *folder_ + "/carve_full", Options());  // makes sure <session>/reconstruction is complete
  std::filesystem::copy(session + "/reconstruction", options.reconstruction, std::filesystem::copy_options::recursive);
  const std::string depth = options.reconstruction + "/view_3/depth.tiff";
  cv::Mat blank = ReadImage(depth);
  blank.setTo(std::numeric_limits<float>::quiet_NaN());
  WriteFloatTiff(depth, blank);
  const CarveScanSummary summary = CarveScan(session, *folder_ + "/carve_blank", options);
  EXPECT_EQ(summary.views_without_points, std::vector<int>{3});
  EXPECT_EQ(summary.views.size(), 11u);
  EXPECT_EQ(summary.metrics.samples_outside, 0);
}

TEST_F(CarveScanTest, EmptyCarveIsReportedAndKept) {
  CarveScanOptions options = Options();
  options.auto_box = false;
  options.carve.box_min_mm = Eigen::Vector3d(-100, -100, 80);  // above the bunny: all of it is seen empty
  options.carve.box_max_mm = Eigen::Vector3d(100, 100, 120);
  const std::string out = *folder_ + "/carve_empty";
  EXPECT_THAT(InputErrorText([&] { CarveScan(*folder_ + "/session", out, options); }),
              HasSubstr("the carve is empty"));
  EXPECT_TRUE(std::filesystem::is_regular_file(out + "/report.json"));
}

TEST(CarveScan, SessionWithoutTurntableIsRejected) {
  const std::string folder = MakeTestFolder();
  SimRigOptions rig;
  rig.rig = ScaledSimCalibration(0.125);
  rig.scene.name = "sphere";
  GrayCodeOptions code;
  code.projector_width = rig.rig.projector.width;
  code.projector_height = rig.rig.projector.height;
  SimulateSession(rig, ToSpec(code), folder + "/session");
  EXPECT_THAT(InputErrorText([&] { CarveScan(folder + "/session", folder + "/carve"); }),
              HasSubstr("has no turntable axis, so the poses of its views are unknown"));
  EXPECT_THAT(InputErrorText([&] { CarveScan(folder + "/nowhere/at/all", folder + "/carve"); }),
              HasSubstr("is neither a session"));
}

}  // namespace
}  // namespace stria
