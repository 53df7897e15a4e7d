// Board observations and the whole calibration through the simulated rig's render path and the Gray decoder:
// the detected camera corners and the local-homography projector corners against the exact corners, then the
// joint calibration against the rig's true calibration.
#include "calib/calibrate_session.h"

#include <cmath>

#include <gtest/gtest.h>

#include "sim/board_session.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kScale = 0.5;  // a 640x512 camera and a 512x384 projector keep the test fast

struct RenderedPoses {
  BoardTruth truth;
  ChessboardSpec board;
  GrayCodeOptions code;
  SimRigOptions rig_options;
};

RenderedPoses MakePoses(int poses, uint64_t seed) {
  RenderedPoses out;
  out.rig_options.rig = ScaledSimCalibration(kScale);
  out.rig_options.scene.name = "board";
  out.rig_options.scene.board_cols = 9;
  out.rig_options.scene.board_rows = 7;
  out.rig_options.scene.board_square_mm = 20;
  out.rig_options.photometry.noise_sigma = 0.01;
  out.rig_options.photometry.supersampling = 2;
  out.rig_options.seed = seed;
  BoardPoseOptions pose_options;
  pose_options.poses = poses;
  pose_options.seed = seed;
  pose_options.margin_px = 6;
  pose_options.max_tilt_deg = 50;
  out.truth = RandomBoardPoses(out.rig_options.rig, out.rig_options.scene, pose_options);
  out.board.cols = 9;
  out.board.rows = 7;
  out.board.square_mm = 20;
  out.code.projector_width = out.rig_options.rig.projector.width;
  out.code.projector_height = out.rig_options.rig.projector.height;
  return out;
}

std::vector<cv::Mat> Render(const RenderedPoses& poses, const SimRigOptions& options, int view) {
  SimRigOptions pose_options = options;
  pose_options.scene.camera_from_board = poses.truth.poses[view].camera_from_board;
  const SimRig rig(pose_options);
  std::vector<cv::Mat> frames;
  const std::vector<GrayFrame> sequence = GrayCodeFrames(poses.code);
  for (size_t i = 0; i < sequence.size(); ++i) {
    frames.push_back(rig.Render(RenderGrayFrame(poses.code, sequence[i]), view * 1000 + static_cast<int>(i)));
  }
  return frames;
}

TEST(CalibrateSession, RenderedTwentyPosesWithOnePercentNoise) {
  const RenderedPoses poses = MakePoses(20, 21);
  const SessionCalibrationOptions options;
  const RigCalibration& rig = poses.rig_options.rig;
  CalibrationData data(poses.board, rig.camera.width, rig.camera.height, rig.projector.width, rig.projector.height);
  double camera_sum = 0, projector_sum = 0;
  int camera_count = 0, projector_count = 0;
  for (int view = 0; view < 20; ++view) {
    const PoseCheck check = ObservePose(Render(poses, poses.rig_options, view), poses.code, poses.board, options,
                                        view, "test session");
    ASSERT_TRUE(check.usable) << "pose " << view << ": " << check.reason;
    const BoardPoseTruth& truth = poses.truth.poses[view];
    for (int k = 0; k < poses.board.NumCorners(); ++k) {
      camera_sum += (check.observation.camera[k] - truth.camera_corners[k]).squaredNorm();
      ++camera_count;
      if (check.observation.projector_valid[k]) {
        projector_sum += (check.observation.projector[k] - truth.projector_corners[k]).squaredNorm();
        ++projector_count;
      }
    }
    EXPECT_GE(check.projector_corners, poses.board.NumCorners() - 2) << "pose " << view;
    data.AddView(check.observation);
  }
  const double camera_rms = std::sqrt(camera_sum / camera_count);
  const double projector_rms = std::sqrt(projector_sum / projector_count);
  std::cout << "corner error vs truth (2-D RMS): camera " << camera_rms << " px, projector " << projector_rms
            << " px over " << projector_count << " corners\n";
  EXPECT_LT(camera_rms, 0.25);  // measured 0.157 (cornerSubPix on the rendered white frame)
  EXPECT_LT(projector_rms, 0.2);  // measured 0.119 (local homographies of sub-pixel codes)

  const CalibrationResult result = data.Solve(options.calibrate);
  ASSERT_TRUE(result.ok) << result.failure;
  std::cout << CalibrationReport(result);
  const RigCalibration& c = result.calibration;
  const auto camera = c.camera.Params(), true_camera = rig.camera.Params();
  const auto projector = c.projector.Params(), true_projector = rig.projector.Params();
  for (int i = 0; i < 4; ++i) {
    std::cout << "param " << i << ": camera error " << camera[i] - true_camera[i] << " (sigma "
              << result.camera_sigma[i] << "), projector error " << projector[i] - true_projector[i] << " (sigma "
              << result.projector_sigma[i] << ")\n";
  }
  const Eigen::AngleAxisd rotation(c.projector_from_camera.rotation.transpose() * rig.projector_from_camera.rotation);
  const double rotation_error_deg = std::abs(rotation.angle()) * 180 / M_PI;
  const double translation_error_mm =
      (c.projector_from_camera.translation - rig.projector_from_camera.translation).norm();
  std::cout << "projector_from_camera error: " << rotation_error_deg << " deg, " << translation_error_mm << " mm\n";
  // Corner errors through the renderer are not independent Gaussian noise (the renderer's supersampling and the
  // decoder's smoothing bias them), so the bounds are wider than at the observation level.
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(std::abs(camera[i] / true_camera[i] - 1), 2e-3);
    EXPECT_LT(std::abs(projector[i] / true_projector[i] - 1), 2e-3);
    EXPECT_LT(std::abs(camera[2 + i] - true_camera[2 + i]), 1.5);
    EXPECT_LT(std::abs(projector[2 + i] - true_projector[2 + i]), 1.5);
  }
  EXPECT_LT(rotation_error_deg, 0.1);
  EXPECT_LT(translation_error_mm, 0.5);
  EXPECT_LT(c.rms_stereo_px, 0.2);
  EXPECT_LE(result.heldout_rms_px, 1.15 * result.training_rms_px);
}

TEST(CalibrateSession, BlurredHalfOutOfViewAndMissingBoardsGetReasons) {
  RenderedPoses poses = MakePoses(1, 4);
  const SessionCalibrationOptions options;
  // Blurred: heavy camera defocus.
  SimRigOptions blurred = poses.rig_options;
  blurred.photometry.camera_defocus_px = 8;
  const PoseCheck blur = ObservePose(Render(poses, blurred, 0), poses.code, poses.board, options, 0, "s");
  EXPECT_FALSE(blur.usable);
  EXPECT_EQ(blur.detection.status, BoardStatus::kBlurred) << blur.reason;
  std::cout << "sharpness: blurred " << blur.detection.sharpness << "\n";
  EXPECT_NE(blur.reason.find("blurred"), std::string::npos);
  // Half out of view: the board's centre on the right border of the camera's image, facing the camera.
  RenderedPoses moved = poses;
  const double depth = 400;
  const LensModel& camera = poses.rig_options.rig.camera;
  const Eigen::Vector3d centre((camera.width - 0.5 - camera.cx) / camera.fx * depth, 0, depth);
  moved.truth.poses[0].camera_from_board =
      Rigid3d(Eigen::Matrix3d::Identity(), centre - Eigen::Vector3d(4 * 20, 3 * 20, 0));
  const PoseCheck out = ObservePose(Render(moved, poses.rig_options, 0), poses.code, poses.board, options, 0, "s");
  EXPECT_FALSE(out.usable);
  EXPECT_EQ(out.detection.status, BoardStatus::kPartlyOutOfView) << out.reason;
  // Not found: the operator gave the wrong board size.
  ChessboardSpec wrong = poses.board;
  wrong.cols = 11;
  const PoseCheck missing = ObservePose(Render(poses, poses.rig_options, 0), poses.code, wrong, options, 0, "s");
  EXPECT_FALSE(missing.usable);
  EXPECT_EQ(missing.detection.status, BoardStatus::kNotFound) << missing.reason;
  std::cout << "sharpness: sharp " << missing.detection.sharpness << "\n";
  EXPECT_NE(missing.reason.find("no 11x7 chessboard found"), std::string::npos) << missing.reason;
}

TEST(CalibrateSession, SessionOnDiskCalibratesAndTooFewPosesSayWhy) {
  RenderedPoses poses = MakePoses(4, 8);
  const std::string folder = MakeTestFolder() + "/session";
  SimulateBoardSession(poses.rig_options, ToSpec(poses.code), poses.truth, folder);
  SessionCalibrationOptions options;
  options.calibrate.cross_validation = false;
  const SessionCalibration calibration = CalibrateSession(folder, poses.board, options);
  ASSERT_TRUE(calibration.result.ok) << calibration.result.failure;
  EXPECT_EQ(calibration.poses.size(), 4u);
  EXPECT_LT(calibration.result.calibration.rms_stereo_px, 0.3);
  // With 5 required poses the same session is too small, and the message says what is missing.
  options.calibrate.min_views = 5;
  const std::string message = InputErrorText([&] { CalibrateSession(folder, poses.board, options); });
  EXPECT_NE(message.find(folder + ": only 4 of 4 poses are usable, a calibration needs at least 5"),
            std::string::npos)
      << message;
}

}  // namespace
}  // namespace stria
