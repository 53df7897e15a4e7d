#include "geometry/fit.h"

#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>
#include <Eigen/Geometry>
#include <Eigen/LU>

#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kSigmas = 5;  // parameter tolerances are this many standard errors
constexpr double kRmsRelativeTolerance = 0.05;

struct PlaneSample {
  std::vector<Eigen::Vector3d> points;
  Eigen::Vector3d normal;  // unit, offset >= 0
  double offset = 0;
  Eigen::Vector3d centre;  // centre of the sampled patch, on the plane
};

// Points uniformly on a `width` x `height` mm patch of a tilted plane about 500 mm away, with Gaussian noise
// of `sigma` mm along the normal.
PlaneSample NoisyPlane(int count, double width, double height, double sigma) {
  PlaneSample sample;
  sample.normal = Eigen::Vector3d(0.2, -0.3, 1).normalized();
  sample.centre = Eigen::Vector3d(40, -25, 500);
  sample.offset = sample.normal.dot(sample.centre);
  const Eigen::Vector3d u = sample.normal.unitOrthogonal();
  const Eigen::Vector3d v = sample.normal.cross(u);
  std::uniform_real_distribution<double> along_u(-width / 2, width / 2), along_v(-height / 2, height / 2);
  std::normal_distribution<double> noise(0, sigma);
  for (int i = 0; i < count; ++i) {
    sample.points.push_back(sample.centre + along_u(TestRng()) * u + along_v(TestRng()) * v +
                            noise(TestRng()) * sample.normal);
  }
  return sample;
}

double Angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b) { return std::atan2(a.cross(b).norm(), a.dot(b)); }

// Standard error of the fitted normal's direction: noise over the spread along the narrower side of the patch.
double NormalStandardError(int count, double narrow_side, double sigma) {
  return sigma / (std::sqrt(static_cast<double>(count)) * narrow_side / std::sqrt(12.0));
}

TEST(FitPlaneTest, RecoversAnExactPlane) {
  const PlaneSample sample = NoisyPlane(100, 200, 100, 0);
  const PlaneFit fit = FitPlane(sample.points);
  ASSERT_TRUE(fit.ok);
  EXPECT_LT(Angle(fit.normal, sample.normal), 1e-12);
  EXPECT_NEAR(fit.offset, sample.offset, 1e-9);
  EXPECT_LT(fit.rms_mm, 1e-10);
  EXPECT_LT(fit.max_abs_mm, 1e-10);
  EXPECT_EQ(fit.num_points, 100);
}

TEST(FitPlaneTest, NoisyPlaneWithinStandardErrorsAndRmsIsSigma) {
  constexpr int kCount = 5000;
  constexpr double kSigma = 0.1, kWidth = 200, kHeight = 150;
  const PlaneSample sample = NoisyPlane(kCount, kWidth, kHeight, kSigma);
  const PlaneFit fit = FitPlane(sample.points);
  ASSERT_TRUE(fit.ok);
  EXPECT_NEAR(fit.normal.norm(), 1, 1e-12);
  EXPECT_GE(fit.offset, 0);
  const double normal_tolerance = kSigmas * NormalStandardError(kCount, kHeight, kSigma);
  EXPECT_LT(Angle(fit.normal, sample.normal), normal_tolerance);
  // The patch centre lies on the true plane; its distance to the fit is the offset error at the points.
  const double offset_tolerance = kSigmas * kSigma / std::sqrt(static_cast<double>(kCount));
  EXPECT_LT(std::abs(fit.normal.dot(sample.centre) - fit.offset), offset_tolerance);
  EXPECT_NEAR(fit.rms_mm, kSigma, kRmsRelativeTolerance * kSigma);
  EXPECT_GT(fit.max_abs_mm, 3 * kSigma);
  EXPECT_LT(fit.max_abs_mm, 6 * kSigma);
  EXPECT_EQ(fit.num_points, kCount);
  std::printf("plane: angle error %.3g rad (tolerance %.3g), rms %.5f mm for sigma %.3f\n",
              Angle(fit.normal, sample.normal), normal_tolerance, fit.rms_mm, kSigma);
}

TEST(FitPlaneTest, NormalPointsAwayFromTheOrigin) {
  PlaneSample sample = NoisyPlane(50, 100, 100, 0);
  for (Eigen::Vector3d& point : sample.points) point.z() = -point.z();  // a plane behind the origin
  const PlaneFit fit = FitPlane(sample.points);
  ASSERT_TRUE(fit.ok);
  EXPECT_GT(fit.offset, 0);
  EXPECT_LT(fit.normal.z(), 0);
  // Through the origin: the largest component is made positive.
  const std::vector<Eigen::Vector3d> through_origin = {{1, 0, 0}, {0, 1, 0}, {-1, -1, 0}, {2, 3, 0}};
  const PlaneFit origin_fit = FitPlane(through_origin);
  ASSERT_TRUE(origin_fit.ok);
  EXPECT_NEAR(origin_fit.offset, 0, 1e-12);
  EXPECT_NEAR(origin_fit.normal.z(), 1, 1e-12);
}

TEST(FitPlaneTest, DegenerateInputsAreNotOk) {
  EXPECT_FALSE(FitPlane({}).ok);
  EXPECT_FALSE(FitPlane({{0, 0, 1}, {1, 0, 1}}).ok);
  EXPECT_EQ(FitPlane({{0, 0, 1}, {1, 0, 1}}).num_points, 2);
  EXPECT_FALSE(FitPlane({{0, 0, 1}, {1, 1, 1}, {2, 2, 1}, {-3, -3, 1}}).ok);  // collinear
  EXPECT_FALSE(FitPlane({{5, 5, 5}, {5, 5, 5}, {5, 5, 5}}).ok);               // one point
  EXPECT_FALSE(FitPlaneRobust({{0, 0, 1}, {1, 0, 1}}).ok);
}

TEST(FitPlaneRobustTest, IgnoresOnePercentOutliers) {
  constexpr int kCount = 5000, kOutliers = 50;
  constexpr double kSigma = 0.1, kWidth = 200, kHeight = 150;
  PlaneSample sample = NoisyPlane(kCount, kWidth, kHeight, kSigma);
  // Stray points 2 to 30 mm in front of the plane (all on one side, the worst case for a plain fit).
  std::uniform_real_distribution<double> distance(2, 30);
  for (int i = 0; i < kOutliers; ++i) {
    sample.points[static_cast<size_t>(i * (kCount / kOutliers))] -= distance(TestRng()) * sample.normal;
  }
  const PlaneFit plain = FitPlane(sample.points);
  ASSERT_TRUE(plain.ok);
  EXPECT_GT(plain.rms_mm, 5 * kSigma) << "the outliers should spoil a plain fit";

  const PlaneFit robust = FitPlaneRobust(sample.points);
  ASSERT_TRUE(robust.ok);
  const int inliers = kCount - kOutliers;
  EXPECT_LT(Angle(robust.normal, sample.normal), kSigmas * NormalStandardError(inliers, kHeight, kSigma));
  EXPECT_LT(std::abs(robust.normal.dot(sample.centre) - robust.offset),
            kSigmas * kSigma / std::sqrt(static_cast<double>(inliers)));
  // The 3-sigma band keeps about 99.7 % of the Gaussian inliers and trims the RMS by ~1.5 %.
  EXPECT_NEAR(robust.rms_mm, kSigma, kRmsRelativeTolerance * kSigma);
  EXPECT_LE(robust.num_points, inliers);
  EXPECT_GE(robust.num_points, static_cast<int>(0.99 * inliers));
  EXPECT_LT(robust.max_abs_mm, 3.5 * kSigma);
  std::printf("robust plane: plain rms %.3f mm, robust rms %.5f mm on %d of %d inliers\n", plain.rms_mm, robust.rms_mm,
              robust.num_points, inliers);
}

TEST(FitPlaneRobustTest, NoiseFreeDataKeepsEveryPoint) {
  const PlaneSample sample = NoisyPlane(200, 100, 100, 0);
  const PlaneFit fit = FitPlaneRobust(sample.points);
  ASSERT_TRUE(fit.ok);
  EXPECT_EQ(fit.num_points, 200);
  EXPECT_LT(Angle(fit.normal, sample.normal), 1e-12);
}

struct SphereSample {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> directions;  // true unit directions from the centre
};

// Points on the cap of the sphere that a camera at the origin sees (directions within `half_angle` of the one
// pointing back to the origin), with Gaussian radial noise.
SphereSample NoisySphereCap(const Eigen::Vector3d& center, double radius, double half_angle, int count, double sigma) {
  SphereSample sample;
  const Eigen::Vector3d towards_camera = -center.normalized();
  const Eigen::Vector3d u = towards_camera.unitOrthogonal();
  const Eigen::Vector3d v = towards_camera.cross(u);
  std::uniform_real_distribution<double> cos_polar(std::cos(half_angle), 1), azimuth(0, 2 * kPi);
  std::normal_distribution<double> noise(0, sigma);
  for (int i = 0; i < count; ++i) {
    const double c = cos_polar(TestRng()), s = std::sqrt(1 - c * c), phi = azimuth(TestRng());
    const Eigen::Vector3d direction = c * towards_camera + s * (std::cos(phi) * u + std::sin(phi) * v);
    sample.directions.push_back(direction);
    sample.points.push_back(center + (radius + noise(TestRng())) * direction);
  }
  return sample;
}

TEST(FitSphereTest, RecoversAnExactSphere) {
  const Eigen::Vector3d center(10, -20, 400);
  const SphereSample sample = NoisySphereCap(center, 25, kPi, 200, 0);
  const SphereFit fit = FitSphere(sample.points);
  ASSERT_TRUE(fit.ok);
  EXPECT_LT((fit.center - center).norm(), 1e-9);
  EXPECT_NEAR(fit.radius, 25, 1e-9);
  EXPECT_LT(fit.rms_mm, 1e-9);
  EXPECT_EQ(fit.num_points, 200);
}

TEST(FitSphereTest, NoisyCapWithinStandardErrorsAndRmsIsSigma) {
  constexpr int kCount = 4000;
  constexpr double kSigma = 0.05, kRadius = 40;
  const Eigen::Vector3d center(30, -20, 600);
  const SphereSample sample = NoisySphereCap(center, kRadius, 70 * kPi / 180, kCount, kSigma);
  const SphereFit fit = FitSphere(sample.points);
  ASSERT_TRUE(fit.ok);
  // Standard errors from the linearised problem at the truth: Cov = σ² (JᵀJ)⁻¹, J_i = [-d_iᵀ, -1].
  Eigen::Matrix4d normal_matrix = Eigen::Matrix4d::Zero();
  for (const Eigen::Vector3d& direction : sample.directions) {
    Eigen::Vector4d row;
    row << -direction, -1;
    normal_matrix += row * row.transpose();
  }
  const Eigen::Vector4d standard_errors = kSigma * normal_matrix.inverse().diagonal().cwiseSqrt();
  for (int k = 0; k < 3; ++k) {
    EXPECT_LT(std::abs(fit.center(k) - center(k)), kSigmas * standard_errors(k)) << "center " << k;
  }
  EXPECT_LT(std::abs(fit.radius - kRadius), kSigmas * standard_errors(3));
  EXPECT_NEAR(fit.rms_mm, kSigma, kRmsRelativeTolerance * kSigma);
  std::printf("sphere: center error %.4f mm, radius error %.4f mm (standard errors %.4f %.4f %.4f %.4f), rms %.5f\n",
              (fit.center - center).norm(), fit.radius - kRadius, standard_errors(0), standard_errors(1),
              standard_errors(2), standard_errors(3), fit.rms_mm);
}

TEST(FitSphereTest, DegenerateInputsAreNotOk) {
  EXPECT_FALSE(FitSphere({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}}).ok);
  std::vector<Eigen::Vector3d> circle;
  for (int i = 0; i < 20; ++i) circle.emplace_back(std::cos(i * 0.3), std::sin(i * 0.3), 5);  // coplanar
  EXPECT_FALSE(FitSphere(circle).ok);
}

}  // namespace
}  // namespace stria
