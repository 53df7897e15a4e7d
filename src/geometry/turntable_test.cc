// The turntable frame's pose and the perturbed turntable that `stria scan --perturb-deg/--perturb-mm` starts the
// registration from: the perturbation has exactly the sizes asked for.
#include "geometry/turntable.h"

#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / kPi;
}

TEST(Turntable, FrameFollowsTheAxisAndTheAngle) {
  const TurntableAxis axis{Eigen::Vector3d(10, -20, 480), Eigen::Vector3d(0, -1, -0.4)};
  const Rigid3d at0 = CameraFromTurntable(axis, 0);
  const Rigid3d at90 = CameraFromTurntable(axis, 90);
  EXPECT_LT((at0.translation - axis.point_mm).norm(), 1e-12);
  EXPECT_LT((at0.rotation.col(2) - axis.direction.normalized()).norm(), 1e-12);  // z along the axis
  EXPECT_NEAR(at0.rotation.determinant(), 1.0, 1e-12);
  // A point of the turntable frame at angle 90 is the angle-0 point turned by 90 degrees right-handed about the axis.
  const Eigen::Vector3d q(30, 5, 12);
  const Eigen::Vector3d u = axis.direction.normalized();
  const Eigen::Vector3d turned = axis.point_mm + AxisAngle(u, kPi / 2) * (at0 * q - axis.point_mm);
  EXPECT_LT((at90 * q - turned).norm(), 1e-9);
}

TEST(Turntable, PerturbationHasTheSizesAskedFor) {
  const TurntableAxis axis{Eigen::Vector3d(0, 0, 500), Eigen::Vector3d(0, -1, -0.4)};
  const Eigen::Vector3d u = axis.direction.normalized();
  for (const uint64_t seed : {1, 2, 3}) {
    const PerturbedTurntable p = PerturbTurntable(axis, 12, 1.0, 1.0, seed);
    EXPECT_NEAR(AngleDeg(p.axis.direction, axis.direction), 1.0, 1e-9) << "seed " << seed;
    const Eigen::Vector3d moved = p.axis.point_mm - axis.point_mm;
    EXPECT_NEAR(moved.norm(), 1.0, 1e-9);
    EXPECT_NEAR(moved.dot(u), 0.0, 1e-9);  // across the axis
    ASSERT_EQ(p.angle_error_deg.size(), 12u);
    EXPECT_EQ(p.angle_error_deg[0], 0.0);
    int positive = 0;
    for (size_t i = 1; i < p.angle_error_deg.size(); ++i) {
      EXPECT_EQ(std::abs(p.angle_error_deg[i]), 1.0);
      positive += p.angle_error_deg[i] > 0 ? 1 : 0;
    }
    EXPECT_GT(positive, 0);  // random signs: both occur among 11 views (for these seeds)
    EXPECT_LT(positive, 11);
    // The same seed gives the same perturbation; another seed another one.
    const PerturbedTurntable again = PerturbTurntable(axis, 12, 1.0, 1.0, seed);
    EXPECT_EQ(again.axis.direction, p.axis.direction);
    EXPECT_EQ(again.angle_error_deg, p.angle_error_deg);
    EXPECT_GT((PerturbTurntable(axis, 12, 1.0, 1.0, seed + 10).axis.point_mm - p.axis.point_mm).norm(), 1e-6);
  }
  const PerturbedTurntable none = PerturbTurntable(axis, 3, 0, 0, 1);
  EXPECT_EQ(none.axis.direction, axis.direction);
  EXPECT_EQ(none.axis.point_mm, axis.point_mm);
  EXPECT_EQ(none.angle_error_deg, std::vector<double>(3, 0.0));
}

}  // namespace
}  // namespace stria
