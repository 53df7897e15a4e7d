// The turntable frame (docs/conventions.md): a frame fixed to the object on a turntable, with its origin at a
// point of the axis and its z axis along the axis direction. Multi-view sessions record the axis in the camera
// frame; a view's pose follows from it and the view's turntable angle.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/rigid3.h"

namespace stria {

struct TurntableAxis {
  Eigen::Vector3d point_mm = Eigen::Vector3d(0, 0, 500);  // a point on the axis, camera frame, mm
  Eigen::Vector3d direction = Eigen::Vector3d(0, -1, 0);  // the axis, camera frame (any non-zero length)
};

// camera_from_turntable of the view at `angle_deg`: the object turned by angle_deg right-handed about the axis.
// The turntable frame's origin is axis.point_mm; its z is the unit axis direction; its x is the camera's x made
// perpendicular to the axis (the camera's z when the axis is along the camera's x); y = z x x. So at angle 0 a
// point q of the turntable frame is at point_mm + R0 q in the camera, and at angle a at point_mm + R0 Rz(a) q.
// A zero direction is a caller bug (InternalError).
Rigid3d CameraFromTurntable(const TurntableAxis& axis, double angle_deg);

// A turntable known only roughly, as a registration starts from it (`stria scan --perturb-deg D --perturb-mm M`,
// the registration's check on simulated sessions): the axis direction turned by exactly `deg` degrees about a
// random direction across it, the axis point moved exactly `mm` across the axis (another random direction), and
// every view's angle but the first off by +deg or -deg (random signs). Drawn from `seed` (mt19937_64); deg = mm = 0
// gives the axis unchanged and no angle errors.
struct PerturbedTurntable {
  TurntableAxis axis;
  std::vector<double> angle_error_deg;  // per view, degrees; [0] = 0
};
PerturbedTurntable PerturbTurntable(const TurntableAxis& axis, int views, double deg, double mm, uint64_t seed);

}  // namespace stria
