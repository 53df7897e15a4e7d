#include "geometry/fit.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>

#include "util/error.h"

namespace stria {
namespace {

// Points whose second-largest spread is below this share of the largest are treated as collinear.
constexpr double kCollinearEigenvalueRatio = 1e-12;
// The robust plane fit never narrows its inlier band below this many mm (noise-free data would otherwise
// reject points for rounding).
constexpr double kMinInlierThresholdMm = 0.01;
// The algebraic sphere system is treated as rank deficient (coplanar points) below this relative threshold.
constexpr double kSphereRankThreshold = 1e-10;
constexpr int kMaxSphereIterations = 50;
constexpr double kSphereStepTolerance = 1e-12;  // relative to the radius

Eigen::Vector3d Centroid(const std::vector<Eigen::Vector3d>& points) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& point : points) sum += point;
  return sum / static_cast<double>(points.size());
}

// Orients the normal so that the offset is positive (the normal points away from the origin); a plane through the
// origin gets a normal whose largest component is positive.
void OrientPlane(PlaneFit* fit) {
  bool flip = fit->offset < 0;
  if (fit->offset == 0) {
    Eigen::Index largest = 0;
    fit->normal.cwiseAbs().maxCoeff(&largest);
    flip = fit->normal(largest) < 0;
  }
  if (flip) {
    fit->normal = -fit->normal;
    fit->offset = -fit->offset;
  }
}

void FillPlaneResiduals(const std::vector<Eigen::Vector3d>& points, PlaneFit* fit) {
  double sum_squares = 0;
  double max_abs = 0;
  for (const Eigen::Vector3d& point : points) {
    const double distance = fit->normal.dot(point) - fit->offset;
    sum_squares += distance * distance;
    max_abs = std::max(max_abs, std::abs(distance));
  }
  fit->rms_mm = std::sqrt(sum_squares / static_cast<double>(points.size()));
  fit->max_abs_mm = max_abs;
  fit->num_points = static_cast<int>(points.size());
}

SphereFit AlgebraicSphere(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& centroid) {
  // |p|² = 2 c·p + k with p relative to the centroid and k = r² − |c|².
  const Eigen::Index n = static_cast<Eigen::Index>(points.size());
  Eigen::MatrixXd a(n, 4);
  Eigen::VectorXd b(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d p = points[static_cast<size_t>(i)] - centroid;
    a.row(i) << 2 * p.x(), 2 * p.y(), 2 * p.z(), 1;
    b(i) = p.squaredNorm();
  }
  SphereFit fit;
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  qr.setThreshold(kSphereRankThreshold);
  if (qr.rank() < 4) return fit;
  const Eigen::Vector4d solution = qr.solve(b);
  const Eigen::Vector3d center = solution.head<3>();
  const double radius_squared = solution(3) + center.squaredNorm();
  if (!(radius_squared > 0)) return fit;
  fit.center = center + centroid;
  fit.radius = std::sqrt(radius_squared);
  fit.ok = true;
  return fit;
}

}  // namespace

PlaneFit FitPlane(const std::vector<Eigen::Vector3d>& points) {
  PlaneFit fit;
  fit.num_points = static_cast<int>(points.size());
  if (points.size() < 3) return fit;
  const Eigen::Vector3d centroid = Centroid(points);
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& point : points) {
    const Eigen::Vector3d d = point - centroid;
    scatter += d * d.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(scatter);
  if (solver.info() != Eigen::Success) return fit;
  const Eigen::Vector3d eigenvalues = solver.eigenvalues();  // ascending
  if (!(eigenvalues(1) > kCollinearEigenvalueRatio * eigenvalues(2))) return fit;
  fit.normal = solver.eigenvectors().col(0).normalized();
  fit.offset = fit.normal.dot(centroid);
  OrientPlane(&fit);
  FillPlaneResiduals(points, &fit);
  fit.ok = true;
  return fit;
}

PlaneFit FitPlaneRobust(const std::vector<Eigen::Vector3d>& points, double inlier_sigma, int iterations) {
  STRIA_CHECK(inlier_sigma > 0) << "inlier_sigma = " << inlier_sigma;
  STRIA_CHECK(iterations >= 0) << "iterations = " << iterations;
  PlaneFit fit = FitPlane(points);
  std::vector<Eigen::Vector3d> inliers;
  inliers.reserve(points.size());
  for (int iteration = 0; iteration < iterations && fit.ok; ++iteration) {
    const double threshold = std::max(inlier_sigma * fit.rms_mm, kMinInlierThresholdMm);
    inliers.clear();
    for (const Eigen::Vector3d& point : points) {
      if (std::abs(fit.normal.dot(point) - fit.offset) <= threshold) inliers.push_back(point);
    }
    const PlaneFit refit = FitPlane(inliers);
    if (!refit.ok) break;
    fit = refit;
  }
  return fit;
}

SphereFit FitSphere(const std::vector<Eigen::Vector3d>& points) {
  SphereFit fit;
  fit.num_points = static_cast<int>(points.size());
  if (points.size() < 4) return fit;
  const Eigen::Vector3d centroid = Centroid(points);
  SphereFit algebraic = AlgebraicSphere(points, centroid);
  if (!algebraic.ok) return fit;

  // Gauss-Newton on e_i = |p_i − c| − r over (c, r), centred at the centroid for conditioning.
  Eigen::Vector3d center = algebraic.center - centroid;
  double radius = algebraic.radius;
  for (int iteration = 0; iteration < kMaxSphereIterations; ++iteration) {
    Eigen::Matrix4d normal_matrix = Eigen::Matrix4d::Zero();
    Eigen::Vector4d gradient = Eigen::Vector4d::Zero();
    for (const Eigen::Vector3d& point : points) {
      const Eigen::Vector3d d = point - centroid - center;
      const double length = d.norm();
      if (!(length > 0)) continue;
      Eigen::Vector4d jacobian;
      jacobian << -d / length, -1;
      const double residual = length - radius;
      normal_matrix += jacobian * jacobian.transpose();
      gradient += jacobian * residual;
    }
    const Eigen::Vector4d step = normal_matrix.ldlt().solve(-gradient);
    if (!step.allFinite()) break;
    center += step.head<3>();
    radius += step(3);
    if (step.norm() < kSphereStepTolerance * std::abs(radius)) break;
  }
  if (!(radius > 0) || !center.allFinite()) return fit;

  fit.center = center + centroid;
  fit.radius = radius;
  double sum_squares = 0;
  for (const Eigen::Vector3d& point : points) {
    const double residual = (point - fit.center).norm() - radius;
    sum_squares += residual * residual;
  }
  fit.rms_mm = std::sqrt(sum_squares / static_cast<double>(points.size()));
  fit.ok = true;
  return fit;
}

}  // namespace stria
