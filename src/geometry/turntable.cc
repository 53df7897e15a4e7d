#include "geometry/turntable.h"

#include <cmath>
#include <random>

#include "geometry/random_draw.h"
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

PerturbedTurntable PerturbTurntable(const TurntableAxis& axis, int views, double deg, double mm, uint64_t seed) {
  STRIA_CHECK_GT(axis.direction.norm(), 0.0) << "turntable axis direction is zero";
  STRIA_CHECK(views >= 0 && deg >= 0 && mm >= 0) << views << " " << deg << " " << mm;
  PerturbedTurntable result;
  result.axis = axis;
  result.angle_error_deg.assign(static_cast<size_t>(views), 0.0);
  if (deg == 0 && mm == 0) return result;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Vector3d u = axis.direction.normalized();
  auto across = [&] { return DrawVector3(normal, rng).cross(u).normalized(); };
  result.axis.direction = AxisAngle(across(), deg * 3.14159265358979323846 / 180) * u;
  result.axis.point_mm = axis.point_mm + mm * across();
  for (size_t i = 1; i < result.angle_error_deg.size(); ++i) result.angle_error_deg[i] = normal(rng) > 0 ? deg : -deg;
  return result;
}

}  // namespace stria
