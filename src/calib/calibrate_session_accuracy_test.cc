// A 20-pose calibration through the simulated rig's render path and the Gray decoder: the detected camera corners
// and the local-homography projector corners against the exact corners, then the joint calibration against the
// rig's true calibration, with the corners alone and with the dense plane-constrained samples. Release only: the
// sanitizer pass of tools/run-tests excludes calib/.*accuracy_test by name (rendering 20 poses there took minutes;
// calibrate_session_test runs the same code on fewer poses).
#include "calib/calibrate_session.h"

#include <cmath>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "util/test_util.h"

namespace stria {
namespace {

TEST(CalibrateSession, RenderedTwentyPosesWithOnePercentNoise) {
  const RenderedBoards poses = MakeRenderedBoards(20, 21);
  const SessionCalibrationOptions options;
  const RigCalibration& rig = poses.rig_options.rig;
  CalibrationData data(poses.board, rig.camera.width, rig.camera.height, rig.projector.width, rig.projector.height);
  double camera_sum = 0, projector_sum = 0;
  int camera_count = 0, projector_count = 0;
  for (int view = 0; view < 20; ++view) {
    const PoseCheck check = ObservePose(RenderBoardPose(poses, poses.rig_options, view), poses.code, poses.board, options,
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

  // The same poses with the dense plane-constrained samples (CalibrateOptions::dense): measured against the truth
  // beside the corners-only solve, with the same bounds.
  CalibrateOptions dense_options = options.calibrate;
  dense_options.dense = true;
  const CalibrationResult dense = data.Solve(dense_options);
  ASSERT_TRUE(dense.ok) << dense.failure;
  std::cout << CalibrationReport(dense);
  EXPECT_GT(dense.dense_points, 20 * 100);
  const RigCalibration& d = dense.calibration;
  const auto dense_camera = d.camera.Params(), dense_projector = d.projector.Params();
  const char* names[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < LensModel::kNumParams; ++i) {
    std::cout << names[i] << ": camera error corners " << camera[i] - true_camera[i] << " (sigma "
              << result.camera_sigma[i] << ") dense " << dense_camera[i] - true_camera[i] << " (sigma "
              << dense.camera_sigma[i] << "); projector error corners " << projector[i] - true_projector[i]
              << " (sigma " << result.projector_sigma[i] << ") dense " << dense_projector[i] - true_projector[i]
              << " (sigma " << dense.projector_sigma[i] << ")\n";
  }
  const Eigen::AngleAxisd dense_rotation(d.projector_from_camera.rotation.transpose() *
                                         rig.projector_from_camera.rotation);
  const double dense_rotation_error_deg = std::abs(dense_rotation.angle()) * 180 / M_PI;
  const double dense_translation_error_mm =
      (d.projector_from_camera.translation - rig.projector_from_camera.translation).norm();
  std::cout << "projector_from_camera error: corners " << rotation_error_deg << " deg, " << translation_error_mm
            << " mm; dense " << dense_rotation_error_deg << " deg, " << dense_translation_error_mm << " mm\n";
  // With the dense samples this pose set meets the bounds (measured: principal points within 0.40 px,
  // 0.014 deg and 0.046 mm), asserted here; their sigmas are 0.26-0.41 px, so for the principal points this is a
  // statement about these deterministic poses and noise draws (about 1.5 sigma), not a 3-sigma bound.
  for (int i = 0; i < 2; ++i) {
    EXPECT_LT(std::abs(dense_camera[i] / true_camera[i] - 1), 1e-3);
    EXPECT_LT(std::abs(dense_projector[i] / true_projector[i] - 1), 1e-3);
    EXPECT_LT(std::abs(dense_camera[2 + i] - true_camera[2 + i]), 0.5);
    EXPECT_LT(std::abs(dense_projector[2 + i] - true_projector[2 + i]), 0.5);
  }
  EXPECT_LT(dense_rotation_error_deg, 0.05);
  EXPECT_LT(dense_translation_error_mm, 0.1);
  for (const int i : {4, 5}) {  // k1, k2 closer to the truth than with the corners alone
    EXPECT_LT(std::abs(dense_camera[i] - true_camera[i]), std::abs(camera[i] - true_camera[i]));
    EXPECT_LT(std::abs(dense_projector[i] - true_projector[i]), std::abs(projector[i] - true_projector[i]));
  }
  EXPECT_LT(d.rms_stereo_px, 0.2);
}

}  // namespace
}  // namespace stria
