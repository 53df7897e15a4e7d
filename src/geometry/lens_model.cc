#include "geometry/lens_model.h"

#include <cmath>

#include <Eigen/LU>

#include "util/options.h"

namespace stria {
namespace {

constexpr int kMaxUndistortIterations = 50;
constexpr int kMaxStepHalvings = 10;
// Undistort stops after a Gauss-Newton step shorter than this (normalised units); the error left after that step
// is of the order of its square, i.e. at rounding level.
constexpr double kUndistortStepTolerance = 1e-12;
constexpr double kMinJacobianDeterminant = 1e-12;

// 1 + k1 r² + k2 r⁴ + k3 r⁶.
double RadialFactor(const std::array<double, 5>& dist, double r2) {
  return 1 + r2 * (dist[0] + r2 * (dist[1] + r2 * dist[4]));
}

}  // namespace

std::string LensModel::Check() const {
  STRIA_CHECK_OPTION_GT(width, 0);
  STRIA_CHECK_OPTION_GT(height, 0);
  STRIA_CHECK_OPTION(std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy),
                     "fx, fy, cx, cy must be finite");
  STRIA_CHECK_OPTION_GT(fx, 0.0);
  STRIA_CHECK_OPTION_GT(fy, 0.0);
  for (const double coefficient : dist) {
    STRIA_CHECK_OPTION(std::isfinite(coefficient), "distortion coefficients must be finite");
  }
  return {};
}

Eigen::Matrix3d LensModel::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

bool LensModel::HasDistortion() const {
  for (const double coefficient : dist) {
    if (coefficient != 0) return true;
  }
  return false;
}

Eigen::Vector2d LensModel::Distort(const Eigen::Vector2d& normalised, Eigen::Matrix2d* dd_dn) const {
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double x = normalised.x(), y = normalised.y();
  const double x2 = x * x, y2 = y * y, xy = x * y;
  const double r2 = x2 + y2;
  const double radial = RadialFactor(dist, r2);
  const Eigen::Vector2d distorted(x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x2),
                                  y * radial + p1 * (r2 + 2 * y2) + 2 * p2 * xy);
  if (dd_dn != nullptr) {
    const double dradial_dr2 = k1 + r2 * (2 * k2 + 3 * k3 * r2);
    (*dd_dn)(0, 0) = radial + 2 * x2 * dradial_dr2 + 2 * p1 * y + 6 * p2 * x;
    (*dd_dn)(0, 1) = 2 * xy * dradial_dr2 + 2 * p1 * x + 2 * p2 * y;
    (*dd_dn)(1, 0) = 2 * xy * dradial_dr2 + 2 * p1 * x + 2 * p2 * y;
    (*dd_dn)(1, 1) = radial + 2 * y2 * dradial_dr2 + 6 * p1 * y + 2 * p2 * x;
  }
  return distorted;
}

bool LensModel::Undistort(const Eigen::Vector2d& distorted, Eigen::Vector2d* normalised) const {
  return Undistort(distorted, distorted, normalised);
}

bool LensModel::Undistort(const Eigen::Vector2d& distorted, const Eigen::Vector2d& start,
                          Eigen::Vector2d* normalised) const {
  STRIA_CHECK(normalised != nullptr);
  Eigen::Vector2d estimate = start;
  Eigen::Matrix2d jacobian;
  Eigen::Vector2d residual = Distort(estimate, &jacobian) - distorted;
  for (int iteration = 0; iteration < kMaxUndistortIterations; ++iteration) {
    const double determinant = jacobian.determinant();
    if (!(std::abs(determinant) > kMinJacobianDeterminant)) break;
    const Eigen::Vector2d step = jacobian.inverse() * residual;
    if (!step.allFinite()) break;
    if (step.norm() < kUndistortStepTolerance) {
      *normalised = estimate - step;
      // The Jacobian at `estimate` serves for the solution, which is within the tolerance of it.
      return determinant > 0 && RadialFactor(dist, normalised->squaredNorm()) > 0;
    }
    // Halve the step while it makes the residual worse, so that a strong lens cannot throw the iterate past the
    // fold of the distortion polynomial.
    double scale = 1;
    Eigen::Vector2d candidate;
    Eigen::Matrix2d candidate_jacobian;
    Eigen::Vector2d candidate_residual;
    for (int halving = 0;; ++halving) {
      candidate = estimate - scale * step;
      candidate_residual = Distort(candidate, &candidate_jacobian) - distorted;
      if (candidate_residual.squaredNorm() <= residual.squaredNorm() || halving == kMaxStepHalvings) break;
      scale *= 0.5;
    }
    estimate = candidate;
    jacobian = candidate_jacobian;
    residual = candidate_residual;
  }
  *normalised = estimate;
  return false;
}

bool LensModel::IsPhysicalPreimage(const Eigen::Vector2d& normalised) const {
  Eigen::Matrix2d dd_dn;
  Distort(normalised, &dd_dn);
  return RadialFactor(dist, normalised.squaredNorm()) > 0 && dd_dn.determinant() > 0;
}

bool LensModel::Project(const Eigen::Vector3d& point, Eigen::Vector2d* pixel, Eigen::Matrix<double, 2, 3>* dq_dpoint,
                        Eigen::Matrix<double, 2, kNumParams>* dq_dparams) const {
  STRIA_CHECK(pixel != nullptr);
  if (!(point.z() > 0)) return false;
  const double inverse_z = 1 / point.z();
  const Eigen::Vector2d normalised(point.x() * inverse_z, point.y() * inverse_z);
  Eigen::Matrix2d dd_dn;
  const Eigen::Vector2d distorted = Distort(normalised, dq_dpoint != nullptr ? &dd_dn : nullptr);
  *pixel = Eigen::Vector2d(fx * distorted.x() + cx, fy * distorted.y() + cy);

  if (dq_dpoint != nullptr) {
    Eigen::Matrix<double, 2, 3> dn_dpoint;
    dn_dpoint << inverse_z, 0, -normalised.x() * inverse_z, 0, inverse_z, -normalised.y() * inverse_z;
    const Eigen::Matrix<double, 2, 3> dd_dpoint = dd_dn * dn_dpoint;
    dq_dpoint->row(0) = fx * dd_dpoint.row(0);
    dq_dpoint->row(1) = fy * dd_dpoint.row(1);
  }
  if (dq_dparams != nullptr) {
    const double x = normalised.x(), y = normalised.y();
    const double r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
    dq_dparams->setZero();
    (*dq_dparams)(0, 0) = distorted.x();
    (*dq_dparams)(1, 1) = distorted.y();
    (*dq_dparams)(0, 2) = 1;
    (*dq_dparams)(1, 3) = 1;
    (*dq_dparams)(0, 4) = fx * x * r2;
    (*dq_dparams)(1, 4) = fy * y * r2;
    (*dq_dparams)(0, 5) = fx * x * r4;
    (*dq_dparams)(1, 5) = fy * y * r4;
    (*dq_dparams)(0, 6) = fx * 2 * x * y;
    (*dq_dparams)(1, 6) = fy * (r2 + 2 * y * y);
    (*dq_dparams)(0, 7) = fx * (r2 + 2 * x * x);
    (*dq_dparams)(1, 7) = fy * 2 * x * y;
    (*dq_dparams)(0, 8) = fx * x * r6;
    (*dq_dparams)(1, 8) = fy * y * r6;
  }
  return true;
}

bool LensModel::Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const {
  STRIA_CHECK(direction != nullptr);
  const Eigen::Vector2d distorted((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  Eigen::Vector2d normalised;
  const bool converged = Undistort(distorted, &normalised);
  *direction = Eigen::Vector3d(normalised.x(), normalised.y(), 1);
  return converged;
}

bool LensModel::InImage(const Eigen::Vector2d& pixel) const {
  return pixel.x() >= -0.5 && pixel.x() <= width - 0.5 && pixel.y() >= -0.5 && pixel.y() <= height - 0.5;
}

std::array<double, LensModel::kNumParams> LensModel::Params() const {
  return {fx, fy, cx, cy, dist[0], dist[1], dist[2], dist[3], dist[4]};
}

void LensModel::SetParams(const std::array<double, kNumParams>& params) {
  fx = params[0];
  fy = params[1];
  cx = params[2];
  cy = params[3];
  for (int i = 0; i < 5; ++i) dist[static_cast<size_t>(i)] = params[static_cast<size_t>(4 + i)];
}

}  // namespace stria
