#include "geometry/rigid3.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/LU>

#include "util/error.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kTolerance = 1e-12;
constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d RandomVector(double scale) {
  std::uniform_real_distribution<double> uniform(-scale, scale);
  return Eigen::Vector3d(uniform(TestRng()), uniform(TestRng()), uniform(TestRng()));
}

Rigid3d RandomRigid() {
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  return Rigid3d(AxisAngle(RandomVector(1), angle(TestRng())), RandomVector(500));
}

void ExpectRotation(const Eigen::Matrix3d& rotation) {
  EXPECT_LT((rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), kTolerance);
  EXPECT_NEAR(rotation.determinant(), 1.0, kTolerance);
}

TEST(AxisAngleTest, MatchesEigenAngleAxis) {
  std::uniform_real_distribution<double> angle(-2 * kPi, 2 * kPi);
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d axis = RandomVector(1).normalized();
    const double theta = angle(TestRng());
    const Eigen::Matrix3d ours = AxisAngle(axis, theta);
    const Eigen::Matrix3d eigen = Eigen::AngleAxisd(theta, axis).toRotationMatrix();
    EXPECT_LT((ours - eigen).cwiseAbs().maxCoeff(), kTolerance) << axis.transpose() << " " << theta;
    ExpectRotation(ours);
  }
}

TEST(AxisAngleTest, KnownRotationsAndNonUnitAxis) {
  // A quarter turn about +z takes +x to +y (right-handed).
  EXPECT_LT((AxisAngle({0, 0, 1}, kPi / 2) * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(0, 1, 0)).norm(), kTolerance);
  // The axis is normalised: a scaled axis gives the same rotation.
  EXPECT_LT((AxisAngle({0, 0, 5}, 0.3) - AxisAngle({0, 0, 1}, 0.3)).norm(), kTolerance);
  EXPECT_LT((AxisAngle({1, 2, 3}, 0) - Eigen::Matrix3d::Identity()).norm(), kTolerance);
  EXPECT_THROW(AxisAngle(Eigen::Vector3d::Zero(), 1.0), InternalError);
}

TEST(Rigid3Test, InverseUndoesTheTransform) {
  for (int i = 0; i < 100; ++i) {
    const Rigid3d b_from_a = RandomRigid();
    const Rigid3d a_from_b = Inverse(b_from_a);
    const Eigen::Vector3d point = RandomVector(1000);
    EXPECT_LT((a_from_b * (b_from_a * point) - point).norm(), kTolerance * 1e3);
    const Rigid3d identity = a_from_b * b_from_a;
    EXPECT_LT((identity.rotation - Eigen::Matrix3d::Identity()).norm(), kTolerance);
    EXPECT_LT(identity.translation.norm(), kTolerance * 1e3);
    // The origin of b seen in a is where a_from_b puts b's origin: -Rᵀ t.
    EXPECT_LT((a_from_b.OriginOfAInB() + b_from_a.rotation.transpose() * b_from_a.translation).norm(),
              kTolerance * 1e3);
  }
}

TEST(Rigid3Test, CompositionIsAssociativeAndChainsFrames) {
  for (int i = 0; i < 100; ++i) {
    const Rigid3d b_from_a = RandomRigid();
    const Rigid3d c_from_b = RandomRigid();
    const Rigid3d d_from_c = RandomRigid();
    const Eigen::Vector3d point_in_a = RandomVector(1000);
    const Rigid3d c_from_a = c_from_b * b_from_a;
    EXPECT_LT((c_from_a * point_in_a - c_from_b * (b_from_a * point_in_a)).norm(), kTolerance * 1e4);
    ExpectRotation(c_from_a.rotation);
    const Rigid3d left = (d_from_c * c_from_b) * b_from_a;
    const Rigid3d right = d_from_c * (c_from_b * b_from_a);
    EXPECT_LT((left.rotation - right.rotation).norm(), kTolerance);
    EXPECT_LT((left.translation - right.translation).norm(), kTolerance * 1e4);
    // Inverse of a composition is the reversed composition of inverses.
    const Rigid3d a_from_c = Inverse(c_from_a);
    const Rigid3d reversed = Inverse(b_from_a) * Inverse(c_from_b);
    EXPECT_LT((a_from_c.rotation - reversed.rotation).norm(), kTolerance);
    EXPECT_LT((a_from_c.translation - reversed.translation).norm(), kTolerance * 1e4);
    // Rotate ignores the translation.
    EXPECT_LT((b_from_a.Rotate(point_in_a) - b_from_a.rotation * point_in_a).norm(), kTolerance);
  }
}

TEST(LookAtTest, TargetLandsOnTheOpticalAxisAndUpPointsToMinusY) {
  for (int i = 0; i < 200; ++i) {
    const Eigen::Vector3d eye = RandomVector(1000);
    const Eigen::Vector3d target = RandomVector(1000);
    const Eigen::Vector3d up = RandomVector(1).normalized();
    const Eigen::Vector3d view = (target - eye).normalized();
    if (std::abs(up.dot(view)) > 0.99) continue;  // nearly parallel: tested separately
    const Rigid3d device_from_world = LookAt(eye, target, up);
    ExpectRotation(device_from_world.rotation);
    // The eye is the device's centre; the target projects to the principal point (x = y = 0, in front).
    EXPECT_LT((device_from_world * eye).norm(), 1e-9);
    const Eigen::Vector3d target_in_device = device_from_world * target;
    EXPECT_NEAR(target_in_device.x(), 0, 1e-9);
    EXPECT_NEAR(target_in_device.y(), 0, 1e-9);
    EXPECT_NEAR(target_in_device.z(), (target - eye).norm(), 1e-9);
    // World "up" is image up, i.e. the device's -y, with no sideways (x) component.
    const Eigen::Vector3d up_in_device = device_from_world.Rotate(up);
    EXPECT_NEAR(up_in_device.x(), 0, kTolerance);
    EXPECT_LT(up_in_device.y(), 0);
    // x right: in a right-handed frame x = y × z, with y = down = -up and z = the view direction.
    const Eigen::Vector3d right_in_world = (-up).cross(view).normalized();
    EXPECT_GT(device_from_world.Rotate(right_in_world).x(), 0);
  }
}

TEST(LookAtTest, DefaultIsTheCameraFrame) {
  // A device at the origin looking along +z with the default up (0, -1, 0) is the camera frame itself.
  const Rigid3d pose = LookAt(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, 100));
  EXPECT_LT((pose.rotation - Eigen::Matrix3d::Identity()).norm(), kTolerance);
  EXPECT_LT(pose.translation.norm(), kTolerance);
  // Looking along +x with world up +z, worked out by hand.
  const Rigid3d side = LookAt(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(10, 0, 0), Eigen::Vector3d(0, 0, 1));
  Eigen::Matrix3d expected;
  expected << 0, -1, 0,  // device x (right) = world -y
      0, 0, -1,          // device y (down) = world -z
      1, 0, 0;           // device z (forward) = world +x
  EXPECT_LT((side.rotation - expected).norm(), kTolerance);
}

TEST(LookAtTest, UpParallelToTheViewStillGivesARotation) {
  const Eigen::Vector3d eye(0, -500, 0);
  const Eigen::Vector3d target(0, 0, 0);
  const Rigid3d pose = LookAt(eye, target, Eigen::Vector3d(0, -1, 0));
  ExpectRotation(pose.rotation);
  const Eigen::Vector3d target_in_device = pose * target;
  EXPECT_NEAR(target_in_device.x(), 0, 1e-9);
  EXPECT_NEAR(target_in_device.y(), 0, 1e-9);
  EXPECT_NEAR(target_in_device.z(), 500, 1e-9);
  EXPECT_THROW(LookAt(eye, eye), InternalError);
}

}  // namespace
}  // namespace stria
