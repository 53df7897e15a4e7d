// A 20-pose calibration through the simulated rig's render path and the Gray decoder: the detected camera corners
// and the local-homography projector corners against the exact corners, then the joint calibration against the
// rig's true calibration, with the corners alone and with the dense plane-constrained samples; and the issue's
// plane check on the same rendered poses (a rendered plane scan triangulated with the recovered and with the true
// calibration). Release only: the sanitizer pass of tools/run-tests excludes calib/.*accuracy_test by name
// (rendering 20 poses there took minutes; calibrate_session_test runs the same code on fewer poses).
#include "calib/calibrate_session.h"

#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "calib/calib_test_plane.h"
#include "util/test_util.h"

namespace stria {
namespace {

// The 20 rendered poses (seed 21: the rig scaled by 0.5, 1 % noise, supersampling 2, the 9x7 board of 20 mm),
// each checked by ObservePose (the path of stria calibrate) with the saddle-fitted camera corners
// (CornerRefinement::kSaddleFit), rendered once for both tests of this file.
struct RenderedSession {
  RenderedBoards poses;
  SessionCalibrationOptions options;
  std::vector<PoseCheck> checks;
  CalibrationData data{NineBySevenBoard(), 1, 1, 1, 1};  // replaced with the rig's image sizes, then the views
};

const RenderedSession& TwentyRenderedPoses() {
  static const RenderedSession session = [] {
    RenderedSession s;
    s.options.detect.refinement = CornerRefinement::kSaddleFit;  // the saddle-fitted camera corners
    s.poses = MakeRenderedBoards(20, 21);
    const RigCalibration& rig = s.poses.rig_options.rig;
    s.data = CalibrationData(s.poses.board, rig.camera.width, rig.camera.height, rig.projector.width,
                             rig.projector.height);
    for (int view = 0; view < 20; ++view) {
      s.checks.push_back(ObservePose(RenderBoardPose(s.poses, s.poses.rig_options, view), s.poses.code, s.poses.board,
                                     s.options, view, "test session"));
      if (s.checks.back().usable) s.data.AddView(s.checks.back().observation);
    }
    return s;
  }();
  return session;
}

TEST(CalibrateSession, RenderedTwentyPosesWithOnePercentNoise) {
  const RenderedSession& session = TwentyRenderedPoses();
  const RenderedBoards& poses = session.poses;
  const SessionCalibrationOptions& options = session.options;
  const RigCalibration& rig = poses.rig_options.rig;
  const CalibrationData& data = session.data;
  double camera_sum = 0, projector_sum = 0;
  int camera_count = 0, projector_count = 0;
  for (int view = 0; view < 20; ++view) {
    const PoseCheck& check = session.checks[static_cast<size_t>(view)];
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
  }
  const double camera_rms = std::sqrt(camera_sum / camera_count);
  const double projector_rms = std::sqrt(projector_sum / projector_count);
  std::cout << "corner error vs truth (2-D RMS): camera " << camera_rms << " px, projector " << projector_rms
            << " px over " << projector_count << " corners\n";
  // Measured 0.018 px (saddle fit; cornerSubPix alone 0.070) and 0.014 px (local homographies of sub-pixel codes
  // at the saddle-fitted corners); with the renderer's 2 x 2 point sampling of the board's edges before, 0.046 and
  // 0.035 px (cornerSubPix 0.157 and 0.119: the camera corner's error carries into the projector's).
  EXPECT_LT(camera_rms, 0.03);
  EXPECT_LT(projector_rms, 0.03);

  const CalibrationResult result = data.Solve(options.calibrate);
  ASSERT_TRUE(result.ok) << result.failure;
  std::cout << CalibrationReport(result);
  const RigCalibration& c = result.calibration;
  const auto camera = c.camera.Params(), true_camera = rig.camera.Params();
  const auto projector = c.projector.Params(), true_projector = rig.projector.Params();
  const ExtrinsicError extrinsic = PrintErrorsAgainstTruth(result, rig);
  // The bounds (measured: focal lengths within 1e-4, principal points within 0.11 px at sigmas of
  // 0.06-0.10, 0.0053 deg and 0.025 mm; with the renderer's 2 x 2 point-sampled edges before the edge pass, 0.002
  // deg and 0.068 mm at about twice the sigmas, and the bounds here were 2e-3, 1.5 px, 0.1 deg and 0.5 mm).
  // Deterministic poses and noise draws: a statement about them, not a 3-sigma bound.
  ExpectIntrinsicsNear(c, rig, 1e-3, 0.5);
  EXPECT_LT(extrinsic.rotation_deg, 0.05);
  EXPECT_LT(extrinsic.translation_mm, 0.1);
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
  const ExtrinsicError dense_extrinsic = ProjectorFromCameraError(d, rig);
  std::cout << "projector_from_camera error: corners " << extrinsic.rotation_deg << " deg, "
            << extrinsic.translation_mm << " mm; dense " << dense_extrinsic.rotation_deg << " deg, "
            << dense_extrinsic.translation_mm << " mm\n";
  // With the dense samples too (measured: principal points within 0.12 px, 0.0049 deg and 0.022 mm), asserted here;
  // their sigmas are 0.05-0.08 px, so this is a statement about these deterministic poses and noise draws, not a
  // 3-sigma bound.
  ExpectIntrinsicsNear(d, rig, 1e-3, 0.5);
  EXPECT_LT(dense_extrinsic.rotation_deg, 0.05);
  EXPECT_LT(dense_extrinsic.translation_mm, 0.1);
  // The dense samples add information: every free parameter's sigma shrinks (measured: by 11-24 %), and k1, k2
  // stay within 3 sigmas of the truth with either solve. (With the regular 2 x 2 sampling the corners were biased
  // and the dense solve's k1, k2 were the closer; now the two are within a sigma of each other.)
  for (int i = 0; i < LensModel::kNumParams; ++i) {
    EXPECT_LT(dense.camera_sigma[i], result.camera_sigma[i]) << names[i];
    EXPECT_LT(dense.projector_sigma[i], result.projector_sigma[i]) << names[i];
  }
  for (const int i : {4, 5}) {
    EXPECT_LT(std::abs(camera[i] - true_camera[i]), 3 * result.camera_sigma[i]) << names[i];
    EXPECT_LT(std::abs(projector[i] - true_projector[i]), 3 * result.projector_sigma[i]) << names[i];
    EXPECT_LT(std::abs(dense_camera[i] - true_camera[i]), 3 * dense.camera_sigma[i]) << names[i];
    EXPECT_LT(std::abs(dense_projector[i] - true_projector[i]), 3 * dense.projector_sigma[i]) << names[i];
  }
  EXPECT_LT(d.rms_stereo_px, 0.2);
}

// The plane check through the full decode path: the 20 rendered poses above (board found, corners
// saddle-fitted, projector corners from local homographies of the decoded codes, dense samples decoded on the
// white squares), calibrated by Stria with the dense plane-constrained samples and the four-coefficient model of
// the true lenses (k3 fixed); the default plane scene rendered and decoded once (calib_test_plane.h) and
// triangulated with the recovered and with the true calibration. Asserted: plane-fit RMS within 10 % of the true
// calibration's, and every free parameter within 3 reported sigmas of the truth. The same poses with the corners
// alone are printed beside it (not asserted). This checks these deterministic poses, not every 20-pose set: of 9
// pose configurations measured, all 9 are within 1.1 (1.009-1.090; docs/calibration.md, "The renderer's edge
// pixels"); with cornerSubPix corners these poses give 1.039 x and two others 1.33 and 1.52 x.
TEST(CalibrateSession, PlaneScannedWithTheRenderedCalibrationWithinTenPercent) {
  const RenderedSession& session = TwentyRenderedPoses();
  ASSERT_EQ(session.data.NumViews(), 20);
  const RigCalibration& rig = session.poses.rig_options.rig;
  const PlaneScan scan = ScanPlane(0.5);
  const PlaneFit truth = FitScan(scan.truth, scan.codes);
  ASSERT_TRUE(truth.ok);
  std::printf("true calibration: plane RMS %.4f mm over %d points; decoder error on the plane %.4f px\n", truth.rms_mm,
              truth.num_points, scan.decoder_error_px);
  const auto solve = [&](bool dense, bool fix_k3) {
    CalibrateOptions options = session.options.calibrate;
    options.cross_validation = false;
    options.dense = dense;
    options.fix_k3 = fix_k3;
    const CalibrationResult r = session.data.Solve(options);
    EXPECT_TRUE(r.ok) << r.failure;
    const PlaneFit fit = FitScan(r.calibration, scan.codes);
    EXPECT_TRUE(fit.ok);
    std::printf("%s, k3 %s: plane RMS %.4f mm (%.3f x the true calibration's); projection sigma max camera %.3f, "
                "projector %.3f px; dense samples %d (sigma %.4f px)\n",
                dense ? "corners + dense" : "corners alone", fix_k3 ? "fixed" : "free", fit.rms_mm,
                fit.rms_mm / truth.rms_mm, r.camera_projection_sigma_max_px, r.projector_projection_sigma_max_px,
                r.dense_points, r.sigma_dense_px);
    return std::make_pair(r, fit);
  };
  const auto [result, fit] = solve(true, true);
  ASSERT_TRUE(result.ok);
  EXPECT_LT(fit.rms_mm, 1.1 * truth.rms_mm);  // measured 1.010 x (1.089 with the 2 x 2 point-sampled edges)

  // 3 sigmas (measured: at most 2.5 sigma; 1.12 with the point-sampled edges, whose corners pulled less).
  const RigCalibration& c = result.calibration;
  const auto camera = c.camera.Params(), true_camera = rig.camera.Params();
  const auto projector = c.projector.Params(), true_projector = rig.projector.Params();
  const char* names[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
  for (int i = 0; i < LensModel::kNumParams; ++i) {
    std::printf("%s: camera error %+.5f (sigma %.5f), projector error %+.5f (sigma %.5f)\n", names[i],
                camera[i] - true_camera[i], result.camera_sigma[i], projector[i] - true_projector[i],
                result.projector_sigma[i]);
    if (i == 8) {  // k3 is fixed at the truth's 0
      EXPECT_EQ(camera[i], 0.0);
      EXPECT_EQ(projector[i], 0.0);
      continue;
    }
    EXPECT_LT(std::abs(camera[i] - true_camera[i]), 3 * result.camera_sigma[i]) << "camera " << names[i];
    EXPECT_LT(std::abs(projector[i] - true_projector[i]), 3 * result.projector_sigma[i]) << "projector " << names[i];
  }
  const Eigen::AngleAxisd rotation(c.projector_from_camera.rotation), true_rotation(rig.projector_from_camera.rotation);
  const Eigen::Vector3d rotation_error_deg =
      (rotation.angle() * rotation.axis() - true_rotation.angle() * true_rotation.axis()) * 180 / M_PI;
  const Eigen::Vector3d translation_error =
      c.projector_from_camera.translation - rig.projector_from_camera.translation;
  for (int i = 0; i < 3; ++i) {
    std::printf("projector_from_camera %d: rotation error %+.5f deg (sigma %.5f), translation error %+.4f mm (sigma "
                "%.4f)\n", i, rotation_error_deg(i), result.rotation_sigma_deg(i), translation_error(i),
                result.translation_sigma_mm(i));
    EXPECT_LT(std::abs(rotation_error_deg(i)), 3 * result.rotation_sigma_deg(i));
    EXPECT_LT(std::abs(translation_error(i)), 3 * result.translation_sigma_mm(i));
  }
  // For the record (not asserted): the corners alone, with k3 fixed and free (measured 1.024 x and 1.87 x; with
  // cornerSubPix corners 1.64 x and 6.2 x).
  solve(false, true);
  solve(false, false);
}

}  // namespace
}  // namespace stria
