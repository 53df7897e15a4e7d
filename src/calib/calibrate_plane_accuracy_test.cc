// The plane check: a plane scanned with a calibration recovered from 20 poses has a plane-fit RMS within
// 10 % of the same scan triangulated with the true calibration. The scan is rendered and decoded once (the rig
// scaled by 0.5: a 640x512 camera, 1 % sensor noise); the calibrations come from observation-level poses (true
// corners through the true lenses plus noise) so that several pose sets stay affordable. Release only
// (RELEASE_ONLY in CMakeLists.txt).
#include <cmath>
#include <cstdio>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "calib/calib_test_plane.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kScale = 0.5;
constexpr double kCornerNoisePx = 0.1;
constexpr int kDensePerView = 1000;

void PrintResult(const char* what, int seed, const PlaneFit& fit, const PlaneFit& truth, const CalibrationResult& r) {
  std::printf("%s, poses seed %d: plane RMS %.4f mm (%.3f x the true calibration's), projection sigma camera max "
              "%.3f mean %.3f px, projector max %.3f mean %.3f px\n",
              what, seed, fit.rms_mm, fit.rms_mm / truth.rms_mm, r.camera_projection_sigma_max_px,
              r.camera_projection_sigma_mean_px, r.projector_projection_sigma_max_px,
              r.projector_projection_sigma_mean_px);
}

// The pose design: the 15x11 board of 12 mm squares at 35 to 65 deg, centres over 90 % of the image, so that the
// boards reach the image corners the plane fills (calib_test_boards.h). Two things make the check pass, both shown:
// the dense plane-constrained samples (CalibrateOptions::dense; here at the noise the decoder shows on the plane
// itself, measured against the exact codes) and the four-coefficient model of the true lenses (fix_k3). With the
// corners alone a pose set's calibration bends the plane by several times the scan noise (printed): the scan's
// per-pixel noise (about 0.01 projector px) is a tenth of the corner noise, and a bound of 10 % of it is below
// what 20 x 165 corners at 0.1 px determine.
TEST(PlaneCheck, TwentyPosesWithDenseSamplesScanThePlaneWithinTenPercent) {
  const PlaneScan scan = ScanPlane(kScale);
  const PlaneFit truth = FitScan(scan.truth, scan.codes);
  std::printf("true calibration: plane RMS %.4f mm over %d points; decoder error %.4f px per coordinate\n",
              truth.rms_mm, truth.num_points, scan.decoder_error_px);
  ASSERT_TRUE(truth.ok);
  EXPECT_GT(truth.num_points, 250000);
  EXPECT_LT(scan.decoder_error_px, 0.05);

  CalibrateOptions options;
  options.cross_validation = false;
  options.fix_k3 = true;
  options.dense = true;
  for (const uint64_t seed : {1, 2, 3}) {
    const SyntheticBoards boards = MakeSyntheticBoards(20, seed, scan.truth);
    const CalibrationResult r =
        ObserveWithNoise(boards, kCornerNoisePx, TestRng(), kDensePerView, scan.decoder_error_px).Solve(options);
    ASSERT_TRUE(r.ok) << r.failure;
    EXPECT_EQ(r.views_rejected, 0);
    const PlaneFit fit = FitScan(r.calibration, scan.codes);
    PrintResult("corners + dense, k3 fixed", static_cast<int>(seed), fit, truth, r);
    EXPECT_LT(fit.rms_mm, 1.1 * truth.rms_mm) << "poses seed " << seed;
    if (seed == 1) {  // the same poses with the corners alone and the full model: for the record, not asserted
      CalibrateOptions corners;
      corners.cross_validation = false;
      const CalibrationResult c = ObserveWithNoise(boards, kCornerNoisePx, TestRng()).Solve(corners);
      ASSERT_TRUE(c.ok) << c.failure;
      PrintResult("corners only, k3 free", static_cast<int>(seed), FitScan(c.calibration, scan.codes), truth, c);
    }
  }
}

}  // namespace
}  // namespace stria
