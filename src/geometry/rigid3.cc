#include "geometry/rigid3.h"

#include <cmath>

#include "util/error.h"

namespace stria {
namespace {

// `up` closer than this (sine of the angle) to the viewing direction is replaced by a world axis.
constexpr double kMinUpSine = 1e-9;

// The world axis least aligned with `direction` (unit).
Eigen::Vector3d LeastAlignedAxis(const Eigen::Vector3d& direction) {
  Eigen::Index axis = 0;
  direction.cwiseAbs().minCoeff(&axis);
  return Eigen::Vector3d::Unit(axis);
}

}  // namespace

Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up) {
  const Eigen::Vector3d forward_unnormalised = target - eye;
  STRIA_CHECK(forward_unnormalised.norm() > 0) << "LookAt: eye and target coincide";
  STRIA_CHECK(up.norm() > 0) << "LookAt: up is zero";
  const Eigen::Vector3d z = forward_unnormalised.normalized();
  Eigen::Vector3d up_unit = up.normalized();
  if (up_unit.cross(z).norm() < kMinUpSine) up_unit = LeastAlignedAxis(z);
  const Eigen::Vector3d y = -(up_unit - up_unit.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d device_from_world_rotation;
  device_from_world_rotation.row(0) = x.transpose();
  device_from_world_rotation.row(1) = y.transpose();
  device_from_world_rotation.row(2) = z.transpose();
  return Rigid3d(device_from_world_rotation, -(device_from_world_rotation * eye));
}

Eigen::Matrix3d AxisAngle(const Eigen::Vector3d& axis, double angle_rad) {
  STRIA_CHECK(axis.norm() > 0) << "AxisAngle: zero axis";
  const Eigen::Vector3d unit = axis.normalized();
  Eigen::Matrix3d cross;
  cross << 0, -unit.z(), unit.y(), unit.z(), 0, -unit.x(), -unit.y(), unit.x(), 0;
  return Eigen::Matrix3d::Identity() + std::sin(angle_rad) * cross + (1 - std::cos(angle_rad)) * cross * cross;
}

}  // namespace stria
