// The lens model of Stria's cameras and projectors: pinhole with OpenCV's five distortion coefficients
// (k1 k2 p1 p2 k3, the "plumb bob" model of cv::projectPoints). A projector is modelled as an inverse camera
// with the same conventions (docs/conventions.md): pixel (0, 0) is the centre of the top-left pixel, x right,
// y down, z forward, points in mm.
//
// With normalised coordinates (x, y) = (X/Z, Y/Z), r² = x² + y²:
//   xd = x (1 + k1 r² + k2 r⁴ + k3 r⁶) + 2 p1 x y + p2 (r² + 2 x²)
//   yd = y (1 + k1 r² + k2 r⁴ + k3 r⁶) + p1 (r² + 2 y²) + 2 p2 x y
//   u = fx xd + cx,  v = fy yd + cy
#pragma once

#include <array>
#include <string>

#include <Eigen/Core>

namespace stria {

struct LensModel {
  int width = 0;   // image size in pixels
  int height = 0;
  double fx = 0, fy = 0;  // focal lengths in pixels
  double cx = 0, cy = 0;  // principal point in pixels (pixel-centre convention)
  std::array<double, 5> dist = {0, 0, 0, 0, 0};  // k1 k2 p1 p2 k3, OpenCV order

  static constexpr int kNumParams = 9;  // fx fy cx cy k1 k2 p1 p2 k3, the order of Jacobian columns

  // "" when valid, else the violated constraint (positive size and focal lengths).
  std::string Check() const;

  Eigen::Matrix3d K() const;
  bool HasDistortion() const;

  // Normalised undistorted (x, y) -> distorted normalised (xd, yd). dd_dn: d(xd,yd)/d(x,y), may be null.
  Eigen::Vector2d Distort(const Eigen::Vector2d& normalised, Eigen::Matrix2d* dd_dn = nullptr) const;

  // Inverse of Distort by Gauss-Newton on the analytic Jacobian, started at the distorted point. Converges to
  // < 1e-12 for every point of the image (corners included) for realistic lenses; returns false when it did not
  // converge within 50 iterations (then `normalised` holds the last iterate), or when it converged to a point that
  // no physical ray gives: beyond the fold of the distortion polynomial (see IsPhysicalPreimage).
  bool Undistort(const Eigen::Vector2d& distorted, Eigen::Vector2d* normalised) const;
  // The same iteration started at `start` (an estimate of the undistorted point, e.g. a neighbour's solution or a
  // table lookup): the same tolerance and result, in fewer iterations when the start is close.
  bool Undistort(const Eigen::Vector2d& distorted, const Eigen::Vector2d& start, Eigen::Vector2d* normalised) const;

  // True when the undistorted point lies where the lens maps rays one to one: the radial factor
  // 1 + k1 r² + k2 r⁴ + k3 r⁶ is positive (the ray is not flipped through the centre) and the Jacobian of Distort
  // has a positive determinant (inside the fold).
  bool IsPhysicalPreimage(const Eigen::Vector2d& normalised) const;

  // Point in the device frame (mm, Z > 0) -> pixel. Returns false when Z <= 0 (the pixel is then undefined).
  // dq_dpoint (2x3) and dq_dparams (2x9, order of kNumParams) may be null.
  bool Project(const Eigen::Vector3d& point, Eigen::Vector2d* pixel,
               Eigen::Matrix<double, 2, 3>* dq_dpoint = nullptr,
               Eigen::Matrix<double, 2, kNumParams>* dq_dparams = nullptr) const;

  // Pixel -> ray direction (x, y, 1) with z = 1 (not unit length), undistorted. Returns false when the
  // undistortion did not converge.
  bool Unproject(const Eigen::Vector2d& pixel, Eigen::Vector3d* direction) const;

  // True when the pixel lies in [-0.5, width - 0.5] x [-0.5, height - 0.5], the area the image covers.
  bool InImage(const Eigen::Vector2d& pixel) const;

  std::array<double, kNumParams> Params() const;
  void SetParams(const std::array<double, kNumParams>& params);
};

}  // namespace stria
