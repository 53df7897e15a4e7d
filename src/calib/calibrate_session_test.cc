// Board observations through the simulated rig's render path: a blurred, a half out of view and a missing board
// get their reasons, and a session on disk calibrates (too few poses say why). The accuracy of a 20-pose rendered
// calibration against the truth is calibrate_session_accuracy_test (Release only).
#include "calib/calibrate_session.h"

#include <cmath>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "sim/board_session.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"

namespace stria {
namespace {

// Rays per pixel per axis: 1 under the sanitizers (4x fewer rays; these asserts hold there), else the fixture's 2.
constexpr int kSupersampling = kSanitizedBuild ? 1 : 2;

// Only the white frame of pose `view` rendered, standing in for every frame of the sequence: a pose whose board
// is not found is left out before its codes are decoded, so the other frames are never read (and rendering one
// frame instead of the whole sequence keeps the sanitizer pass short).
std::vector<cv::Mat> RenderWhiteFrameOnly(const RenderedBoards& poses, const SimRigOptions& options, int view) {
  SimRigOptions pose_options = options;
  pose_options.scene.camera_from_board = poses.truth.poses[view].camera_from_board;
  const SimRig rig(pose_options);
  const std::vector<GrayFrame> sequence = GrayCodeFrames(poses.code);
  cv::Mat white;
  for (size_t i = 0; i < sequence.size(); ++i) {
    if (sequence[i].kind == GrayFrame::Kind::kWhite) {
      white = rig.Render(RenderGrayFrame(poses.code, sequence[i]), view * 1000 + static_cast<int>(i));
    }
  }
  return std::vector<cv::Mat>(sequence.size(), white);
}

TEST(CalibrateSession, BlurredHalfOutOfViewAndMissingBoardsGetReasons) {
  RenderedBoards poses = MakeRenderedBoards(1, 4, 0.5, NineBySevenBoard(), 0, kSupersampling);
  const SessionCalibrationOptions options;
  // Blurred: heavy camera defocus.
  SimRigOptions blurred = poses.rig_options;
  blurred.photometry.camera_defocus_px = 8;
  const PoseCheck blur = ObservePose(RenderWhiteFrameOnly(poses, blurred, 0), poses.code, poses.board, options, 0, "s");
  EXPECT_FALSE(blur.usable);
  EXPECT_EQ(blur.detection.status, BoardStatus::kBlurred) << blur.reason;
  std::cout << "sharpness: blurred " << blur.detection.sharpness << "\n";
  EXPECT_NE(blur.reason.find("blurred"), std::string::npos);
  // Half out of view: the board's centre on the right border of the camera's image, facing the camera.
  RenderedBoards moved = poses;
  const double depth = 400;
  const LensModel& camera = poses.rig_options.rig.camera;
  const Eigen::Vector3d centre((camera.width - 0.5 - camera.cx) / camera.fx * depth, 0, depth);
  moved.truth.poses[0].camera_from_board =
      Rigid3d(Eigen::Matrix3d::Identity(), centre - Eigen::Vector3d(4 * 20, 3 * 20, 0));
  const PoseCheck out = ObservePose(RenderWhiteFrameOnly(moved, poses.rig_options, 0), poses.code, poses.board, options, 0, "s");
  EXPECT_FALSE(out.usable);
  EXPECT_EQ(out.detection.status, BoardStatus::kPartlyOutOfView) << out.reason;
  // Not found: the operator gave the wrong board size.
  ChessboardSpec wrong = poses.board;
  wrong.cols = 11;
  const PoseCheck missing = ObservePose(RenderWhiteFrameOnly(poses, poses.rig_options, 0), poses.code, wrong, options, 0, "s");
  EXPECT_FALSE(missing.usable);
  EXPECT_EQ(missing.detection.status, BoardStatus::kNotFound) << missing.reason;
  std::cout << "sharpness: sharp " << missing.detection.sharpness << "\n";
  EXPECT_NE(missing.reason.find("no 11x7 chessboard found"), std::string::npos) << missing.reason;
}

TEST(CalibrateSession, SessionOnDiskCalibratesAndTooFewPosesSayWhy) {
  // Under the sanitizers 3 poses (rendering and decoding dominate there), the same asserts.
  const int kPoses = kSanitizedBuild ? 3 : 4;
  RenderedBoards poses = MakeRenderedBoards(kPoses, 8);
  const std::string folder = MakeTestFolder() + "/session";
  SimulateBoardSession(poses.rig_options, ToSpec(poses.code), poses.truth, folder);
  SessionCalibrationOptions options;
  options.calibrate.cross_validation = false;
  const SessionCalibration calibration = CalibrateSession(folder, poses.board, options);
  ASSERT_TRUE(calibration.result.ok) << calibration.result.failure;
  EXPECT_EQ(calibration.poses.size(), static_cast<size_t>(kPoses));
  std::cout << "stereo RMS " << calibration.result.calibration.rms_stereo_px << " px from " << kPoses << " poses\n";
  EXPECT_LT(calibration.result.calibration.rms_stereo_px, 0.3);
  // With one more pose required the same session is too small, and the message says what is missing.
  options.calibrate.min_views = kPoses + 1;
  const std::string message = InputErrorText([&] { CalibrateSession(folder, poses.board, options); });
  const std::string n = std::to_string(kPoses);
  EXPECT_NE(message.find(folder + ": only " + n + " of " + n + " poses are usable, a calibration needs at least " +
                         std::to_string(kPoses + 1)),
            std::string::npos)
      << message;
}

}  // namespace
}  // namespace stria
