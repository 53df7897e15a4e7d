// The joint calibration at the observation level (true corner positions from the simulated rig's lenses plus
// Gaussian noise of known sigma): outlier and bad-view rejection, fixed parameters, too few poses, and the dense
// plane-constrained observations against the truth. Cheap enough for the sanitizer pass; the accuracy against
// the tolerances (20 poses, Monte Carlo) is calibrate_accuracy_test.
#include "calib/calibrate.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "geometry/random_draw.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kNoisePx = 0.1;

TEST(Calibrate, GrossOutliersAndABadViewAreRejectedAndReported) {
  const SyntheticBoards s = MakeSyntheticBoards(12, 3);
  std::mt19937_64& rng = TestRng();
  const CalibrationData clean = ObserveWithNoise(s, kNoisePx, rng);
  const RigCalibration& truth = s.truth.calibration;
  CalibrationData data(s.board, truth.camera.width, truth.camera.height, truth.projector.width,
                       truth.projector.height);
  std::normal_distribution<double> wide(0.0, 2.0);
  for (int v = 0; v < clean.NumViews(); ++v) {
    ViewObservation view = clean.views()[v];
    if (v == 2) view.camera[10] += Eigen::Vector2d(8, -6);    // gross errors
    if (v == 5) view.projector[30] += Eigen::Vector2d(-9, 4);
    if (v == 7) {
      for (Eigen::Vector2d& p : view.projector) p += DrawVector2(wide, rng);  // a bad view
    }
    data.AddView(view);
  }
  CalibrateOptions options;
  options.cross_validation = false;
  const CalibrationResult result = data.Solve(options);
  ASSERT_TRUE(result.ok) << result.failure;
  EXPECT_EQ(result.views[2].camera_outliers, 1);
  EXPECT_EQ(result.views[5].projector_outliers, 1);
  EXPECT_FALSE(result.views[7].used);
  EXPECT_NE(result.views[7].reason.find("rejected: "), std::string::npos) << result.views[7].reason;
  EXPECT_EQ(result.views_rejected, 1);
  EXPECT_LT(std::abs(result.calibration.camera.fx / truth.camera.fx - 1), 1e-3);
  EXPECT_LT(std::abs(result.calibration.projector.fx / truth.projector.fx - 1), 1e-3);
  const std::string report = CalibrationReport(result);
  EXPECT_NE(report.find("view 7 rejected"), std::string::npos) << report;
}

TEST(Calibrate, FixedParametersStayFixed) {
  const SyntheticBoards s = MakeSyntheticBoards(10, 9);
  CalibrateOptions options;
  options.fix_k3 = true;
  options.fix_tangential = true;  // cross-validation stays on: the sanitizer pass runs it here
  const CalibrationResult result = ObserveWithNoise(s, kNoisePx, TestRng()).Solve(options);
  ASSERT_TRUE(result.ok) << result.failure;
  // Each held-out pose reprojects with the others' calibration about as well as in training (noise 0.1 px).
  ASSERT_GT(result.heldout_rms_px, 0);
  EXPECT_LE(result.heldout_rms_px, 1.15 * result.training_rms_px);
  EXPECT_EQ(result.calibration.camera.dist[4], 0.0);
  EXPECT_EQ(result.calibration.projector.dist[2], 0.0);
  EXPECT_EQ(result.calibration.projector.dist[3], 0.0);
  EXPECT_EQ(result.camera_sigma[8], 0.0);
  EXPECT_GT(result.camera_sigma[4], 0.0);
}

TEST(Calibrate, TooFewPosesSayWhatIsMissing) {
  const SyntheticBoards s = MakeSyntheticBoards(2, 1);
  const CalibrationData data = ObserveWithNoise(s, kNoisePx, TestRng());
  const std::string message = InputErrorText([&] { data.Solve(CalibrateOptions(), "session scans/cal"); });
  EXPECT_NE(message.find("session scans/cal: only 2 poses with the board found"), std::string::npos) << message;
  EXPECT_NE(message.find("Capture more board poses"), std::string::npos) << message;
}


TEST(Calibrate, ExactDenseSamplesKeepTheTruthAndNoisyOnesAreWeightedAndRejected) {
  const SyntheticBoards s = MakeSyntheticBoards(8, 13);
  const RigCalibration& truth = s.truth.calibration;
  CalibrateOptions options;
  options.cross_validation = false;
  options.dense = true;
  // Nearly exact corners and dense samples (0.001 px noise): the solution comes back to the truth at that scale and
  // the dense residuals are at the noise, so the dense residual's unprojection and plane intersection add no error
  // of their own (a bias of 0.01 px would show).
  std::mt19937_64 exact_rng(17);
  const CalibrationResult exact = ObserveWithNoise(s, 1e-3, exact_rng, 50, 1e-3).Solve(options);
  ASSERT_TRUE(exact.ok) << exact.failure;
  EXPECT_EQ(exact.dense_points, 8 * 50);
  EXPECT_NEAR(exact.sigma_dense_px, 1e-3, 2e-4);
  EXPECT_LT(exact.rms_dense_px, 2e-3);  // 2-D RMS of 0.001 px per coordinate: 0.0014
  const auto true_camera = truth.camera.Params(), true_projector = truth.projector.Params();
  const auto camera = exact.calibration.camera.Params(), projector = exact.calibration.projector.Params();
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(camera[i], true_camera[i], 0.05) << i;
    EXPECT_NEAR(projector[i], true_projector[i], 0.05) << i;
  }
  EXPECT_LT((exact.calibration.projector_from_camera.translation - truth.projector_from_camera.translation).norm(),
            0.01);
  // Noisy corners (0.1 px) and dense samples (0.05 px) with two gross dense errors: the dense sigma is estimated,
  // the gross ones rejected, and the dense samples tighten the projector's principal point.
  std::mt19937_64 rng(99);
  CalibrationData noisy = ObserveWithNoise(s, kNoisePx, rng, 200, 0.05);
  CalibrationData with_gross(s.board, truth.camera.width, truth.camera.height, truth.projector.width,
                             truth.projector.height);
  for (int v = 0; v < noisy.NumViews(); ++v) {
    ViewObservation view = noisy.views()[v];
    if (v == 1) view.dense[7].projector += Eigen::Vector2d(6, -5);
    if (v == 4) view.dense[30].projector += Eigen::Vector2d(-4, 7);
    with_gross.AddView(view);
  }
  const CalibrationResult dense = with_gross.Solve(options);
  ASSERT_TRUE(dense.ok) << dense.failure;
  EXPECT_NEAR(dense.sigma_dense_px, 0.05, 0.01);
  EXPECT_GE(dense.dense_outliers, 2);
  EXPECT_LE(dense.dense_outliers, 4);  // the two gross errors, perhaps a tail sample
  options.dense = false;
  const CalibrationResult corners_only = with_gross.Solve(options);
  ASSERT_TRUE(corners_only.ok) << corners_only.failure;
  std::cout << "projector cx sigma: corners " << corners_only.projector_sigma[2] << " px, with dense "
            << dense.projector_sigma[2] << " px; cy " << corners_only.projector_sigma[3] << " / "
            << dense.projector_sigma[3] << " px\n";
  EXPECT_LT(dense.projector_sigma[2], corners_only.projector_sigma[2]);
  EXPECT_LT(dense.projector_sigma[3], corners_only.projector_sigma[3]);
  for (int i = 0; i < LensModel::kNumParams; ++i) {
    EXPECT_LT(std::abs(dense.calibration.projector.Params()[i] - true_projector[i]), 4 * dense.projector_sigma[i])
        << "projector parameter " << i;
  }
  EXPECT_NE(CalibrationReport(dense).find("dense plane-constrained samples"), std::string::npos);
}

}  // namespace
}  // namespace stria
