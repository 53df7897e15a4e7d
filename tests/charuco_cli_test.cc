// `stria simulate --board charuco:...` then `stria calibrate --board charuco:...` end to end, as an operator runs
// them, on the simulated rig scaled by 0.5 (640x512 camera, 512x384 projector): poses partly out of the camera's
// view are used, the file holds the board, and the calibration matches the rig's truth within the file's own
// sigmas. Bad ChArUco input gives exit status 2 and a message naming the flag or the session.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "geometry/calibration.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"
#include "stria_runner.h"

namespace stria {
namespace {

#ifdef STRIA_SANITIZED_BUILD
constexpr int kPoses = 6;  // ASan: fewer poses, the same asserts
#else
constexpr int kPoses = 8;
#endif
constexpr int kPartialPoses = 2;
constexpr const char* kBoard = "charuco:10x8:20:15:DICT_4X4_50";

TEST(CharucoCli, SimulateAndCalibrateWithPartialViews) {
  const std::string folder = MakeTestFolder();
  const std::string session = folder + "/poses";
  const std::string out = folder + "/rig.yaml";
  StriaRun result = RunStria("simulate --scene board --board " + std::string(kBoard) + " --poses " +
                              std::to_string(kPoses) + " --partial-poses " + std::to_string(kPartialPoses) +
                              " --rig-scale 0.5 --supersampling 2 --noise 0.01 --out " + session);
  ASSERT_EQ(result.status, 0) << result.output;
  result = RunStria("calibrate --session " + session + " --board " + kBoard + " --out " + out +
                    " --min-views 3 --non-interactive");
  ASSERT_EQ(result.status, 0) << result.output;
  std::printf("%s", result.output.c_str());
  // Every pose used; the partial ones with fewer corners than the board's 63.
  EXPECT_EQ(CountOccurrences(result.output, ": ok, "), static_cast<size_t>(kPoses)) << result.output;
  EXPECT_EQ(CountOccurrences(result.output, "(63 of 63 board corners seen)"), static_cast<size_t>(kPoses - kPartialPoses))
      << result.output;

  const RigCalibration read = ReadCalibration(out);
  EXPECT_EQ(read.run.board, "charuco 10x8 squares, 20 mm squares, 15 mm markers, DICT_4X4_50");
  const RigCalibration truth = ScaledSimCalibration(0.5);
  const std::array<double, 9> cam = read.camera.Params(), cam_true = truth.camera.Params();
  const std::array<double, 9> proj = read.projector.Params(), proj_true = truth.projector.Params();
  for (int i = 0; i < 4; ++i) {
    // Few poses: every parameter within 3 of the file's own sigmas (8 poses give principal-point sigmas of about
    // 2 px), focal lengths within 0.3 %, principal points within 8 px.
    EXPECT_NEAR(cam[i], cam_true[i], i < 2 ? 0.003 * cam_true[i] : 8.0) << "camera parameter " << i;
    EXPECT_NEAR(cam[i], cam_true[i], 3 * read.run.camera_sigma[i]) << "camera parameter " << i;
    EXPECT_NEAR(proj[i], proj_true[i], i < 2 ? 0.003 * proj_true[i] : 8.0) << "projector parameter " << i;
    EXPECT_NEAR(proj[i], proj_true[i], 3 * read.run.projector_sigma[i]) << "projector parameter " << i;
    std::printf("parameter %d: camera error %.3f px (sigma %.3f), projector error %.3f px (sigma %.3f)\n", i,
                cam[i] - cam_true[i], read.run.camera_sigma[i], proj[i] - proj_true[i], read.run.projector_sigma[i]);
  }
  const Eigen::Matrix3d dr = read.projector_from_camera.rotation * truth.projector_from_camera.rotation.transpose();
  const double rotation_deg = std::acos(std::min(1.0, 0.5 * (dr.trace() - 1))) * 180 / M_PI;
  const double translation_mm = (read.projector_from_camera.translation - truth.projector_from_camera.translation).norm();
  std::printf("projector_from_camera error %.4f deg, %.3f mm; RMS stereo %.3f px\n", rotation_deg, translation_mm,
              read.rms_stereo_px);
  EXPECT_LT(rotation_deg, 0.2);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(read.projector_from_camera.translation(i), truth.projector_from_camera.translation(i),
                3 * read.run.translation_sigma_mm[i])
        << "t component " << i;
  }
  EXPECT_LT(read.rms_stereo_px, 0.25);

  // The same session with the wrong dictionary: no pose is usable, each says why, and nothing is written.
  const std::string wrong_out = folder + "/wrong.yaml";
  result = RunStria("calibrate --session " + session + " --board charuco:10x8:20:15:DICT_6X6_50 --out " +
                    wrong_out + " --non-interactive");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_NE(result.output.find(session + ": only 0 of " + std::to_string(kPoses) + " poses are usable"),
            std::string::npos)
      << result.output;
  EXPECT_NE(result.output.find("no marker of the charuco 10x8 squares"), std::string::npos) << result.output;
  EXPECT_FALSE(std::filesystem::exists(wrong_out));
}

TEST(CharucoCli, BadBoardFlagsNameTheFlag) {
  const std::string folder = MakeTestFolder();
  StriaRun result = RunStria("calibrate --session " + folder + " --board charuco:10x8:20:15:DICT_FOO --out " +
                              folder + "/rig.yaml --non-interactive");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_NE(result.output.find("stria calibrate --board/--square: dictionary = DICT_FOO; must be one of"),
            std::string::npos)
      << result.output;
  result = RunStria("calibrate --session " + folder + " --board 9x7 --out " + folder + "/rig.yaml --non-interactive");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_NE(result.output.find("stria calibrate --square: no square size given"), std::string::npos)
      << result.output;
  result = RunStria("simulate --scene board --board charuco:10x8:20:25 --out " + folder + "/s");
  EXPECT_EQ(result.status, 2) << result.output;
  EXPECT_NE(result.output.find("stria simulate --board: marker_mm = 25; must be < 20"), std::string::npos)
      << result.output;
}

}  // namespace
}  // namespace stria
