#include "geometry/turntable.h"

#include <cmath>

#include "util/error.h"

namespace stria {

Rigid3d CameraFromTurntable(const TurntableAxis& axis, double angle_deg) {
  STRIA_CHECK_GT(axis.direction.norm(), 0.0) << "turntable axis direction is zero";
  const Eigen::Vector3d z = axis.direction.normalized();
  Eigen::Vector3d x = Eigen::Vector3d::UnitX() - z.x() * z;
  if (x.norm() < 1e-6) x = Eigen::Vector3d::UnitZ() - z.z() * z;
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Eigen::Matrix3d camera_from_turntable0;
  camera_from_turntable0 << x, y, z;
  const double angle = angle_deg * 3.14159265358979323846 / 180.0;
  return Rigid3d(camera_from_turntable0 * AxisAngle(Eigen::Vector3d::UnitZ(), angle), axis.point_mm);
}

}  // namespace stria
