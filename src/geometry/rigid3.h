// Rigid transforms named after what they map: `b_from_a * point_in_a` is `point_in_b`
// (docs/conventions.md). Compose as `c_from_a = c_from_b * b_from_a`; Inverse(b_from_a) is a_from_b.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace stria {

struct Rigid3d {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // orthonormal, det +1
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();   // in mm

  Rigid3d() = default;
  Rigid3d(const Eigen::Matrix3d& r, const Eigen::Vector3d& t) : rotation(r), translation(t) {}

  Eigen::Vector3d operator*(const Eigen::Vector3d& point_in_a) const { return rotation * point_in_a + translation; }
  Rigid3d operator*(const Rigid3d& a_from_x) const {
    return Rigid3d(rotation * a_from_x.rotation, rotation * a_from_x.translation + translation);
  }
  // Rotates a direction (no translation).
  Eigen::Vector3d Rotate(const Eigen::Vector3d& direction_in_a) const { return rotation * direction_in_a; }
  // The camera centre of frame a expressed in b, i.e. the image of the origin of a.
  const Eigen::Vector3d& OriginOfAInB() const { return translation; }
};

inline Rigid3d Inverse(const Rigid3d& b_from_a) {
  const Eigen::Matrix3d r = b_from_a.rotation.transpose();
  return Rigid3d(r, -(r * b_from_a.translation));
}

// The pose of a device at `eye` (in world mm) looking at `target`, with image "up" (the device's -y) as close to
// `up` as possible; returns device_from_world in the camera convention (x right, y down, z forward), so `target`
// lands on the device's +z axis. When `up` is parallel to the viewing direction, the world axis least aligned with
// that direction serves as `up`. eye == target or a zero `up` is a caller bug (InternalError).
Rigid3d LookAt(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
               const Eigen::Vector3d& up = Eigen::Vector3d(0, -1, 0));

// Rotation by `angle_rad` about `axis` (right-handed, Rodrigues' formula); the axis is normalised here and must
// not be zero.
Eigen::Matrix3d AxisAngle(const Eigen::Vector3d& axis, double angle_rad);

}  // namespace stria
