#include "geometry/lens_model.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/LU>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "geometry/rigid3.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kPixelRoundTripTolerance = 1e-9;  // px
constexpr double kNormalisedTolerance = 1e-12;     // normalised image units
constexpr double kJacobianRelativeTolerance = 1e-6;
constexpr double kOpenCvProjectionTolerance = 1e-9;  // px
constexpr int kGridSteps = 48;                       // grid of (kGridSteps + 1)² pixels, corners included

struct SampleLens {
  std::string name;
  LensModel lens;
};

LensModel MakeLens(int width, int height, double fx, double fy, double cx, double cy, std::array<double, 5> dist) {
  LensModel lens;
  lens.width = width;
  lens.height = height;
  lens.fx = fx;
  lens.fy = fy;
  lens.cx = cx;
  lens.cy = cy;
  lens.dist = dist;
  return lens;
}

std::vector<SampleLens> SampleLenses() {
  return {
      {"NoDistortion", MakeLens(640, 480, 600, 600, 319.5, 239.5, {0, 0, 0, 0, 0})},
      {"Barrel", MakeLens(1280, 1024, 1100, 1102, 640.3, 510.8, {-0.3, 0.12, 0.0008, -0.0005, -0.02})},
      {"Pincushion", MakeLens(1920, 1200, 2000, 1998, 962.1, 597.4, {0.25, 0.15, -0.0006, 0.0004, 0.05})},
      {"StrongBarrelAllCoefficients", MakeLens(1280, 1024, 1300, 1300, 655.0, 500.0, {-0.3, 0.2, 0.005, -0.005, -0.1})},
      {"StrongTangential", MakeLens(1280, 960, 1000, 1000, 631.7, 488.2, {-0.1, 0.05, 0.005, -0.005, 0})},
      // A DLP projector: the principal point sits near the bottom edge (offset projection).
      {"ProjectorDlp912x1140", MakeLens(912, 1140, 1500, 1500, 456.2, 1130.0, {-0.08, 0.2, 0.001, -0.002, -0.1})},
      {"Wide1920x1080", MakeLens(1920, 1080, 1200, 1200, 959.5, 539.5, {-0.25, 0.08, -0.0004, 0.0003, -0.01})},
  };
}

std::vector<Eigen::Vector2d> ImageGrid(const LensModel& lens) {
  std::vector<Eigen::Vector2d> pixels;
  for (int i = 0; i <= kGridSteps; ++i) {
    for (int j = 0; j <= kGridSteps; ++j) {
      pixels.emplace_back(-0.5 + lens.width * static_cast<double>(i) / kGridSteps,
                          -0.5 + lens.height * static_cast<double>(j) / kGridSteps);
    }
  }
  return pixels;
}

// The undistorted radius up to which the radial profile r (1 + k1 r² + k2 r⁴ + k3 r⁶) still grows clearly, so that
// every distorted point there has exactly one preimage. Beyond it a polynomial lens folds back (and may even map
// far-out points into the image again), which no real lens does.
double MonotonicRadius(const LensModel& lens) {
  constexpr double kStep = 1e-3, kMaxRadius = 3, kMinSlope = 0.1;
  const double k1 = lens.dist[0], k2 = lens.dist[1], k3 = lens.dist[4];
  double r = 0;
  while (r < kMaxRadius) {
    const double s = (r + kStep) * (r + kStep);
    if (1 + 3 * k1 * s + 5 * k2 * s * s + 7 * k3 * s * s * s < kMinSlope) break;
    r += kStep;
  }
  return r;
}

// Random 3-D points (mm) that project into the image, drawn in the undistorted normalised plane so that the test
// does not rely on Unproject.
std::vector<Eigen::Vector3d> PointsInView(const LensModel& lens, int count) {
  std::uniform_real_distribution<double> normalised(-1.5, 1.5);
  std::uniform_real_distribution<double> depth(100, 3000);
  std::vector<Eigen::Vector3d> points;
  while (static_cast<int>(points.size()) < count) {
    const double z = depth(TestRng());
    const Eigen::Vector3d point(normalised(TestRng()) * z, normalised(TestRng()) * z, z);
    Eigen::Vector2d pixel;
    if (!lens.Project(point, &pixel) || !lens.InImage(pixel)) continue;
    if ((point.head<2>() / z).norm() >= MonotonicRadius(lens)) continue;
    points.push_back(point);
  }
  return points;
}

// Largest |a - b| per column must stay within `relative` times the largest |b| of that column.
template <typename Matrix>
void ExpectColumnsNear(const Matrix& analytic, const Matrix& numeric, double relative, const std::string& what) {
  for (int c = 0; c < analytic.cols(); ++c) {
    const double scale = numeric.col(c).cwiseAbs().maxCoeff();
    const double error = (analytic.col(c) - numeric.col(c)).cwiseAbs().maxCoeff();
    EXPECT_LE(error, relative * scale + 1e-12) << what << " column " << c << "\nanalytic\n"
                                               << analytic << "\nnumeric\n"
                                               << numeric;
  }
}

cv::Mat CameraMatrix(const LensModel& lens) {
  return (cv::Mat_<double>(3, 3) << lens.fx, 0, lens.cx, 0, lens.fy, lens.cy, 0, 0, 1);
}

cv::Mat DistortionCoefficients(const LensModel& lens) {
  return (cv::Mat_<double>(1, 5) << lens.dist[0], lens.dist[1], lens.dist[2], lens.dist[3], lens.dist[4]);
}

void PrintTo(const SampleLens& sample, std::ostream* os) { *os << sample.name; }

class LensPropertyTest : public testing::TestWithParam<SampleLens> {};

TEST_P(LensPropertyTest, IsValid) { EXPECT_EQ(GetParam().lens.Check(), ""); }

TEST_P(LensPropertyTest, ProjectUnprojectRoundTripCoversTheWholeImage) {
  const LensModel& lens = GetParam().lens;
  double worst = 0;
  for (const Eigen::Vector2d& pixel : ImageGrid(lens)) {
    Eigen::Vector3d direction;
    ASSERT_TRUE(lens.Unproject(pixel, &direction)) << pixel.transpose();
    EXPECT_EQ(direction.z(), 1.0);
    Eigen::Vector2d reprojected;
    ASSERT_TRUE(lens.Project(direction * 700.0, &reprojected));
    worst = std::max(worst, (reprojected - pixel).norm());
    EXPECT_LT((reprojected - pixel).norm(), kPixelRoundTripTolerance) << pixel.transpose();
  }
  std::printf("%s: worst project(unproject(pixel)) error over the grid %.3g px\n", GetParam().name.c_str(), worst);
}

TEST_P(LensPropertyTest, UndistortRecoversTrueNormalisedPointsEverywhere) {
  const LensModel& lens = GetParam().lens;
  // True undistorted points on a fine grid of the normalised plane; the ones that land in the image are
  // distorted and must be recovered, corners of the image included.
  const double monotonic_radius = MonotonicRadius(lens);
  int tested = 0;
  double worst = 0;
  for (int i = -150; i <= 150; ++i) {
    for (int j = -150; j <= 150; ++j) {
      const Eigen::Vector2d truth(i * 0.01, j * 0.01);
      Eigen::Vector2d pixel;
      ASSERT_TRUE(lens.Project(Eigen::Vector3d(truth.x(), truth.y(), 1), &pixel));
      const Eigen::Vector2d distorted = lens.Distort(truth);
      if (!lens.InImage(pixel) || truth.norm() >= monotonic_radius) continue;
      Eigen::Vector2d recovered;
      ASSERT_TRUE(lens.Undistort(distorted, &recovered)) << truth.transpose();
      EXPECT_LT((recovered - truth).norm(), kNormalisedTolerance) << truth.transpose();
      worst = std::max(worst, (recovered - truth).norm());
      ++tested;
    }
  }
  EXPECT_GT(tested, 1000);
  std::printf("%s: worst |undistort(distort(n)) - n| over %d points %.3g\n", GetParam().name.c_str(), tested, worst);
  // The exact image corners, whose undistorted points are not on the grid above.
  for (const Eigen::Vector2d& corner :
       {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(lens.width - 0.5, -0.5), Eigen::Vector2d(-0.5, lens.height - 0.5),
        Eigen::Vector2d(lens.width - 0.5, lens.height - 0.5)}) {
    const Eigen::Vector2d distorted((corner.x() - lens.cx) / lens.fx, (corner.y() - lens.cy) / lens.fy);
    Eigen::Vector2d normalised;
    ASSERT_TRUE(lens.Undistort(distorted, &normalised)) << corner.transpose();
    Eigen::Matrix2d dd_dn;
    const Eigen::Vector2d residual = lens.Distort(normalised, &dd_dn) - distorted;
    // The error in the normalised point is the residual mapped back through the Jacobian.
    EXPECT_LT((dd_dn.inverse() * residual).norm(), kNormalisedTolerance) << corner.transpose();
  }
}

TEST_P(LensPropertyTest, UnprojectProjectRoundTripFor3dPoints) {
  const LensModel& lens = GetParam().lens;
  for (const Eigen::Vector3d& point : PointsInView(lens, 500)) {
    Eigen::Vector2d pixel;
    ASSERT_TRUE(lens.Project(point, &pixel));
    Eigen::Vector3d direction;
    ASSERT_TRUE(lens.Unproject(pixel, &direction));
    EXPECT_LT((direction * point.z() - point).norm(), kNormalisedTolerance * point.norm()) << point.transpose();
  }
}

TEST_P(LensPropertyTest, JacobiansMatchCentralDifferences) {
  const LensModel& lens = GetParam().lens;
  for (const Eigen::Vector3d& point : PointsInView(lens, 50)) {
    Eigen::Vector2d pixel;
    Eigen::Matrix<double, 2, 3> dq_dpoint;
    Eigen::Matrix<double, 2, LensModel::kNumParams> dq_dparams;
    ASSERT_TRUE(lens.Project(point, &pixel, &dq_dpoint, &dq_dparams));

    Eigen::Matrix<double, 2, 3> numeric_point;
    const double point_step = 1e-6 * point.norm();
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d plus = point, minus = point;
      plus(k) += point_step;
      minus(k) -= point_step;
      Eigen::Vector2d q_plus, q_minus;
      ASSERT_TRUE(lens.Project(plus, &q_plus));
      ASSERT_TRUE(lens.Project(minus, &q_minus));
      numeric_point.col(k) = (q_plus - q_minus) / (2 * point_step);
    }
    ExpectColumnsNear(dq_dpoint, numeric_point, kJacobianRelativeTolerance, "dq_dpoint");

    Eigen::Matrix<double, 2, LensModel::kNumParams> numeric_params;
    const std::array<double, LensModel::kNumParams> params = lens.Params();
    for (size_t k = 0; k < params.size(); ++k) {
      // The pixel is affine in each single parameter, so even a large step has no truncation error, and it keeps
      // the rounding error of the difference small next to tiny derivatives such as du/dk3 = fx x r⁶ near the centre.
      const double step = 0.5 * std::max(1.0, std::abs(params[k]));
      LensModel plus = lens, minus = lens;
      std::array<double, LensModel::kNumParams> p_plus = params, p_minus = params;
      p_plus[k] += step;
      p_minus[k] -= step;
      plus.SetParams(p_plus);
      minus.SetParams(p_minus);
      Eigen::Vector2d q_plus, q_minus;
      ASSERT_TRUE(plus.Project(point, &q_plus));
      ASSERT_TRUE(minus.Project(point, &q_minus));
      numeric_params.col(static_cast<int>(k)) = (q_plus - q_minus) / (2 * step);
    }
    ExpectColumnsNear(dq_dparams, numeric_params, kJacobianRelativeTolerance, "dq_dparams");

    const Eigen::Vector2d normalised = point.head<2>() / point.z();
    Eigen::Matrix2d dd_dn;
    lens.Distort(normalised, &dd_dn);
    Eigen::Matrix2d numeric_distort;
    constexpr double kNormalisedStep = 1e-7;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d plus = normalised, minus = normalised;
      plus(k) += kNormalisedStep;
      minus(k) -= kNormalisedStep;
      numeric_distort.col(k) = (lens.Distort(plus) - lens.Distort(minus)) / (2 * kNormalisedStep);
    }
    ExpectColumnsNear(dd_dn, numeric_distort, kJacobianRelativeTolerance, "dd_dn");
  }
}

TEST_P(LensPropertyTest, InImageCoversExactlyMinusHalfToSizeMinusHalf) {
  const LensModel& lens = GetParam().lens;
  const double w = lens.width, h = lens.height;
  EXPECT_TRUE(lens.InImage({-0.5, -0.5}));
  EXPECT_TRUE(lens.InImage({w - 0.5, h - 0.5}));
  EXPECT_TRUE(lens.InImage({-0.5, h - 0.5}));
  EXPECT_TRUE(lens.InImage({w - 0.5, -0.5}));
  EXPECT_TRUE(lens.InImage({w / 2, h / 2}));
  constexpr double kJust = 1e-9;
  EXPECT_FALSE(lens.InImage({-0.5 - kJust, h / 2}));
  EXPECT_FALSE(lens.InImage({w - 0.5 + kJust, h / 2}));
  EXPECT_FALSE(lens.InImage({w / 2, -0.5 - kJust}));
  EXPECT_FALSE(lens.InImage({w / 2, h - 0.5 + kJust}));
  EXPECT_FALSE(lens.InImage({std::nan(""), h / 2}));
}

TEST_P(LensPropertyTest, PointsAtOrBehindTheCentreDoNotProject) {
  const LensModel& lens = GetParam().lens;
  Eigen::Vector2d pixel;
  Eigen::Matrix<double, 2, 3> dq_dpoint;
  Eigen::Matrix<double, 2, LensModel::kNumParams> dq_dparams;
  EXPECT_FALSE(lens.Project({10, 20, 0}, &pixel, &dq_dpoint, &dq_dparams));
  EXPECT_FALSE(lens.Project({10, 20, -0.0}, &pixel));
  EXPECT_FALSE(lens.Project({10, 20, -500}, &pixel));
  EXPECT_FALSE(lens.Project({0, 0, -1e-300}, &pixel));
  EXPECT_FALSE(lens.Project({0, 0, std::nan("")}, &pixel));
  EXPECT_TRUE(lens.Project({0, 0, 1e-300}, &pixel));
}

TEST_P(LensPropertyTest, ProjectionAgreesWithOpenCvProjectPoints) {
  const LensModel& lens = GetParam().lens;
  // A device pose that is not the identity, to exercise cv::projectPoints fully; Stria applies it with Rigid3d.
  const Rigid3d device_from_world(AxisAngle(Eigen::Vector3d(0.3, -0.5, 0.8), 0.2), Eigen::Vector3d(5, -3, 20));
  const Rigid3d world_from_device = Inverse(device_from_world);
  const std::vector<Eigen::Vector3d> points_in_device = PointsInView(lens, 300);
  std::vector<cv::Point3d> world_points;
  for (const Eigen::Vector3d& point : points_in_device) {
    const Eigen::Vector3d world = world_from_device * point;
    world_points.emplace_back(world.x(), world.y(), world.z());
  }
  const Eigen::AngleAxisd angle_axis(device_from_world.rotation);
  const Eigen::Vector3d rotation_vector = angle_axis.angle() * angle_axis.axis();
  const cv::Mat rvec = (cv::Mat_<double>(3, 1) << rotation_vector.x(), rotation_vector.y(), rotation_vector.z());
  const cv::Mat tvec = (cv::Mat_<double>(3, 1) << device_from_world.translation.x(), device_from_world.translation.y(),
                        device_from_world.translation.z());
  std::vector<cv::Point2d> projected;
  cv::projectPoints(world_points, rvec, tvec, CameraMatrix(lens), DistortionCoefficients(lens), projected);
  ASSERT_EQ(projected.size(), world_points.size());
  for (size_t i = 0; i < world_points.size(); ++i) {
    Eigen::Vector2d pixel;
    ASSERT_TRUE(lens.Project(
        device_from_world * Eigen::Vector3d(world_points[i].x, world_points[i].y, world_points[i].z), &pixel));
    EXPECT_NEAR(pixel.x(), projected[i].x, kOpenCvProjectionTolerance);
    EXPECT_NEAR(pixel.y(), projected[i].y, kOpenCvProjectionTolerance);
  }
}

TEST_P(LensPropertyTest, JacobiansAgreeWithOpenCvProjectPoints) {
  const LensModel& lens = GetParam().lens;
  const std::vector<Eigen::Vector3d> points = PointsInView(lens, 40);
  std::vector<cv::Point3d> cv_points;
  for (const Eigen::Vector3d& point : points) cv_points.emplace_back(point.x(), point.y(), point.z());
  const cv::Mat zero = cv::Mat::zeros(3, 1, CV_64F);
  std::vector<cv::Point2d> projected;
  cv::Mat jacobian;  // 2N x 15: rvec(3) tvec(3) fx fy cx cy k1 k2 p1 p2 k3
  cv::projectPoints(cv_points, zero, zero, CameraMatrix(lens), DistortionCoefficients(lens), projected, jacobian);
  ASSERT_EQ(jacobian.rows, 2 * static_cast<int>(points.size()));
  ASSERT_EQ(jacobian.cols, 15);
  for (size_t i = 0; i < points.size(); ++i) {
    Eigen::Vector2d pixel;
    Eigen::Matrix<double, 2, 3> dq_dpoint;
    Eigen::Matrix<double, 2, LensModel::kNumParams> dq_dparams;
    ASSERT_TRUE(lens.Project(points[i], &pixel, &dq_dpoint, &dq_dparams));
    Eigen::Matrix<double, 2, 3> opencv_point;  // with the identity pose, d/dtvec is d/dpoint
    Eigen::Matrix<double, 2, LensModel::kNumParams> opencv_params;
    for (int r = 0; r < 2; ++r) {
      const int row = 2 * static_cast<int>(i) + r;
      for (int c = 0; c < 3; ++c) opencv_point(r, c) = jacobian.at<double>(row, 3 + c);
      for (int c = 0; c < LensModel::kNumParams; ++c) opencv_params(r, c) = jacobian.at<double>(row, 6 + c);
    }
    ExpectColumnsNear(dq_dpoint, opencv_point, 1e-9, "dq_dpoint vs OpenCV");
    ExpectColumnsNear(dq_dparams, opencv_params, 1e-9, "dq_dparams vs OpenCV");
  }
}

TEST_P(LensPropertyTest, UndistortionAgreesWithOpenCvUndistortPoints) {
  const LensModel& lens = GetParam().lens;
  const std::vector<Eigen::Vector2d> grid = ImageGrid(lens);
  std::vector<cv::Point2d> pixels;
  for (const Eigen::Vector2d& pixel : grid) pixels.emplace_back(pixel.x(), pixel.y());
  // OpenCV iterates a fixed point; give it plenty of iterations. Its answer is only as good as its own residual,
  // so each point is compared within the error that residual implies (plus our own 1e-12).
  constexpr int kOpenCvIterations = 1000;
  std::vector<cv::Point2d> undistorted;
  cv::undistortPoints(pixels, undistorted, CameraMatrix(lens), DistortionCoefficients(lens), cv::noArray(),
                      cv::noArray(), cv::TermCriteria(cv::TermCriteria::COUNT, kOpenCvIterations, 0));
  ASSERT_EQ(undistorted.size(), grid.size());
  int opencv_converged = 0;
  double worst_difference = 0;
  for (size_t i = 0; i < grid.size(); ++i) {
    const Eigen::Vector2d distorted((grid[i].x() - lens.cx) / lens.fx, (grid[i].y() - lens.cy) / lens.fy);
    Eigen::Vector2d ours;
    ASSERT_TRUE(lens.Undistort(distorted, &ours));
    const Eigen::Vector2d opencv(undistorted[i].x, undistorted[i].y);
    Eigen::Matrix2d dd_dn;
    const Eigen::Vector2d opencv_residual = lens.Distort(opencv, &dd_dn) - distorted;
    const double opencv_error_bound = 2 * (dd_dn.inverse() * opencv_residual).norm();
    if (opencv_error_bound < kNormalisedTolerance) ++opencv_converged;
    const double difference = (ours - opencv).norm();
    worst_difference = std::max(worst_difference, difference);
    EXPECT_LE(difference, opencv_error_bound + kNormalisedTolerance) << grid[i].transpose();
  }
  std::printf("%s: OpenCV converged to 1e-12 at %d of %zu grid pixels; largest |ours - OpenCV| = %.3g\n",
              GetParam().name.c_str(), opencv_converged, grid.size(), worst_difference);
  // The comparison must not be vacuous: OpenCV converges on at least the central part of every sample lens.
  EXPECT_GT(opencv_converged, static_cast<int>(grid.size()) / 2);
}

INSTANTIATE_TEST_SUITE_P(SampleLenses, LensPropertyTest, testing::ValuesIn(SampleLenses()),
                         [](const testing::TestParamInfo<SampleLens>& sample) { return sample.param.name; });

TEST(LensModelTest, CheckReportsInvalidFields) {
  const LensModel valid = MakeLens(640, 480, 600, 610, 320, 240, {0.1, 0, 0, 0, 0});
  EXPECT_EQ(valid.Check(), "");
  LensModel lens = valid;
  lens.width = 0;
  EXPECT_NE(lens.Check().find("width"), std::string::npos);
  lens = valid;
  lens.height = -3;
  EXPECT_NE(lens.Check().find("height"), std::string::npos);
  lens = valid;
  lens.fx = 0;
  EXPECT_NE(lens.Check().find("fx"), std::string::npos);
  lens = valid;
  lens.fy = -600;
  EXPECT_NE(lens.Check().find("fy"), std::string::npos);
  lens = valid;
  lens.cx = std::nan("");
  EXPECT_NE(lens.Check(), "");
  lens = valid;
  lens.fx = std::numeric_limits<double>::infinity();
  EXPECT_NE(lens.Check(), "");
  lens = valid;
  lens.dist[4] = std::nan("");
  EXPECT_NE(lens.Check().find("distortion"), std::string::npos);
}

TEST(LensModelTest, KParamsAndHasDistortion) {
  LensModel lens = MakeLens(640, 480, 600, 610, 320.5, 240.25, {0, 0, 0, 0, 0});
  Eigen::Matrix3d expected;
  expected << 600, 0, 320.5, 0, 610, 240.25, 0, 0, 1;
  EXPECT_EQ(lens.K(), expected);
  EXPECT_FALSE(lens.HasDistortion());
  lens.dist[3] = 1e-6;
  EXPECT_TRUE(lens.HasDistortion());

  lens.SetParams({1, 2, 3, 4, 5, 6, 7, 8, 9});
  EXPECT_EQ(lens.fx, 1);
  EXPECT_EQ(lens.fy, 2);
  EXPECT_EQ(lens.cx, 3);
  EXPECT_EQ(lens.cy, 4);
  EXPECT_EQ(lens.dist, (std::array<double, 5>{5, 6, 7, 8, 9}));
  EXPECT_EQ(lens.Params(), (std::array<double, LensModel::kNumParams>{1, 2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(LensModelTest, DistortFollowsTheHeaderFormula) {
  const LensModel lens = MakeLens(640, 480, 600, 600, 320, 240, {0.1, -0.05, 0.002, -0.003, 0.01});
  const double x = 0.3, y = -0.2, r2 = x * x + y * y;
  const double radial = 1 + 0.1 * r2 - 0.05 * r2 * r2 + 0.01 * r2 * r2 * r2;
  const Eigen::Vector2d expected(x * radial + 2 * 0.002 * x * y - 0.003 * (r2 + 2 * x * x),
                                 y * radial + 0.002 * (r2 + 2 * y * y) + 2 * -0.003 * x * y);
  EXPECT_LT((lens.Distort({x, y}) - expected).norm(), 1e-15);
  Eigen::Vector2d pixel;
  ASSERT_TRUE(lens.Project({x * 400, y * 400, 400}, &pixel));
  EXPECT_NEAR(pixel.x(), 600 * expected.x() + 320, 1e-12);
  EXPECT_NEAR(pixel.y(), 600 * expected.y() + 240, 1e-12);
}

TEST(LensModelTest, UndistortReportsFailureBeyondTheFoldOfTheLens) {
  // With k1 = -1 the distorted radius r (1 - r²) peaks at 2 / (3 √3) ≈ 0.385 for r = 1 / √3: no point in front of
  // the lens distorts to radius 0.6. (x = -1.22 does, mathematically, with a negative radial factor: a ray flipped
  // through the centre, which Undistort must not return as a success.)
  const LensModel lens = MakeLens(640, 480, 600, 600, 320, 240, {-1, 0, 0, 0, 0});
  Eigen::Vector2d normalised;
  EXPECT_FALSE(lens.Undistort({0.6, 0}, &normalised));
  Eigen::Vector3d direction;
  EXPECT_FALSE(lens.Unproject({320 + 0.6 * 600, 240}, &direction));
  // Inside the fold the inner root of r - r³ = 0.3 is the answer, not one of the two outer roots.
  ASSERT_TRUE(lens.Undistort({0.3, 0}, &normalised));
  const double r = normalised.x();
  EXPECT_NEAR(r - r * r * r, 0.3, 1e-15);
  EXPECT_LT(r, 1 / std::sqrt(3.0));
  EXPECT_EQ(normalised.y(), 0);
  EXPECT_TRUE(lens.IsPhysicalPreimage({0.5, 0.2}));   // r² = 0.29 < 1/3: inside the fold
  EXPECT_FALSE(lens.IsPhysicalPreimage({0.7, 0}));    // past the fold: the radius shrinks again
  EXPECT_FALSE(lens.IsPhysicalPreimage({0, -1.22}));  // radial factor 1 - 1.49 < 0: flipped
}

}  // namespace
}  // namespace stria
