// Least-squares fits used to measure scans: planes and spheres.
#pragma once

#include <vector>

#include <Eigen/Core>

namespace stria {

struct PlaneFit {
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit length
  double offset = 0;   // normal . x = offset, in mm
  double rms_mm = 0;   // RMS of point-to-plane distances
  double max_abs_mm = 0;
  int num_points = 0;
  bool ok = false;     // false with fewer than 3 points or collinear points
};

// Total least squares (smallest eigenvector of the covariance). Points in mm. The normal is oriented so that
// offset >= 0 (it points away from the origin, e.g. away from the camera); a plane through the origin gets a normal
// whose largest component is positive.
PlaneFit FitPlane(const std::vector<Eigen::Vector3d>& points);

// Fits a plane robustly: FitPlane, then refits `iterations` times on the points whose distance to the current
// plane is within max(inlier_sigma * current RMS, 0.01 mm), so a few stray points do not spoil a flatness
// measurement. rms_mm and max_abs_mm are over the final inliers; num_points counts them. A refit that would leave
// fewer than 3 (or collinear) inliers is not taken: the previous fit is returned.
PlaneFit FitPlaneRobust(const std::vector<Eigen::Vector3d>& points, double inlier_sigma = 3.0, int iterations = 3);

struct SphereFit {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // mm
  double radius = 0;   // mm
  double rms_mm = 0;   // RMS of |‖x − c‖ − r|
  int num_points = 0;
  bool ok = false;
};

// Algebraic fit refined by Gauss-Newton on the geometric distance. ok is false with fewer than 4 points or when
// the points do not determine a sphere (coplanar, e.g. all on one circle).
SphereFit FitSphere(const std::vector<Eigen::Vector3d>& points);

}  // namespace stria
