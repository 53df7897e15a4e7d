#include "triangulate/triangulate.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <string>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

using Method = TriangulateOptions::Method;

constexpr double kPi = 3.14159265358979323846;
constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
// Ray-ray refinement: Gauss-Newton in depth stops after a step that changed the depth by less than this fraction.
// Each step shrinks the error by a factor of about |residual| / (|dq/dz| z) (~1e-3 for 1 px at 500 mm), so what is
// left is far below float32 resolution (6e-8 relative): measured < 3e-9 with 5 px of noise, in 1.2-1.9 steps.
constexpr double kDepthRelativeTolerance = 1e-5;
constexpr int kMaxDepthIterations = 10;
// Plane methods: Newton stops once the projected coordinate is this close to the measurement (the step computed
// from that residual is still applied, so the result is far closer).
constexpr double kPlaneTolerancePx = 1e-6;
constexpr int kMaxPlaneIterations = 20;
// The projector's undistortion start table: a node every kStartTableStep projector pixels, and one step beyond
// the image on every side (codes a little outside the image still interpolate).
constexpr int kStartTableStep = 8;
constexpr int kStartTableMargin = 1;

const char* MethodName(Method method) {
  switch (method) {
    case Method::kAuto: return "auto";
    case Method::kRayRay: return "ray-ray";
    case Method::kColumnPlane: return "column-plane";
    case Method::kRowPlane: return "row-plane";
  }
  return "?";
}

std::string SizeText(const cv::Size& size) { return std::to_string(size.width) + "x" + std::to_string(size.height); }

Method ResolveMethod(Method requested, const CodeMap& codes) {
  if (requested == Method::kAuto) {
    if (codes.HasU() && codes.HasV()) return Method::kRayRay;
    if (codes.HasU()) return Method::kColumnPlane;
    if (codes.HasV()) return Method::kRowPlane;
    ThrowInputError("code map", "has neither column (u) nor row (v) projector coordinates",
                    "Decode a sequence with column or row codes");
  }
  const bool needs_u = requested != Method::kRowPlane;
  const bool needs_v = requested != Method::kColumnPlane;
  if ((needs_u && !codes.HasU()) || (needs_v && !codes.HasV())) {
    ThrowInputError("TriangulateOptions",
                    std::string("method ") + MethodName(requested) + " needs " +
                        (needs_u && needs_v ? "column and row" : needs_u ? "column" : "row") +
                        " codes, but the code map has " +
                        (codes.HasU() ? "column codes only" : codes.HasV() ? "row codes only" : "neither"),
                    "Use method auto");
  }
  return requested;
}

void CheckCodeMap(const CodeMap& codes, const cv::Size& camera_size) {
  for (const cv::Mat* map : {&codes.u, &codes.v, &codes.confidence, &codes.label}) {
    if (map->empty()) continue;
    if (map->size() != camera_size) {
      ThrowInputError("calibration",
                      "the camera is " + SizeText(camera_size) + " but the code map is " + SizeText(map->size()),
                      "Use the calibration of the camera that captured the scan");
    }
  }
  STRIA_CHECK(codes.u.empty() || codes.u.type() == CV_32FC1);
  STRIA_CHECK(codes.v.empty() || codes.v.type() == CV_32FC1);
  STRIA_CHECK(codes.confidence.empty() || codes.confidence.type() == CV_32FC1);
  STRIA_CHECK(codes.label.empty() || codes.label.type() == CV_8UC1);
}

int NumThreads(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

// `u` or `v` is NaN when the method does not use it.
TriangulatedPoint TriangulatePixel(const PointTriangulator& triangulator, Method method, const cv::Vec2f& ray,
                                   float u, float v) {
  const bool has_u = std::isfinite(u), has_v = std::isfinite(v);
  if (!std::isfinite(ray[0]) || !std::isfinite(ray[1])) return {};
  const Eigen::Vector3d direction(static_cast<double>(ray[0]), static_cast<double>(ray[1]), 1.0);
  switch (method) {
    case Method::kColumnPlane:
      return has_u ? triangulator.ColumnPlane(direction, static_cast<double>(u)) : TriangulatedPoint();
    case Method::kRowPlane:
      return has_v ? triangulator.RowPlane(direction, static_cast<double>(v)) : TriangulatedPoint();
    default:
      return has_u && has_v
                 ? triangulator.RayRay(direction, Eigen::Vector2d(static_cast<double>(u), static_cast<double>(v)))
                 : TriangulatedPoint();
  }
}

}  // namespace

std::string TriangulateOptions::Check() const {
  STRIA_CHECK_OPTION_GT(min_depth_mm, 0.0);
  STRIA_CHECK_OPTION_GT(max_depth_mm, min_depth_mm);
  STRIA_CHECK_OPTION_GT(max_gap_mm, 0.0);
  STRIA_CHECK_OPTION_GE(min_confidence, 0.0);
  STRIA_CHECK_OPTION_LE(min_confidence, 1.0);
  STRIA_CHECK_OPTION_GE(min_ray_angle_deg, 0.0);
  STRIA_CHECK_OPTION_LT(min_ray_angle_deg, 90.0);
  STRIA_CHECK_OPTION_GE(threads, 0);
  return {};
}

DepthResult Triangulate(const RigCalibration& calibration, const CodeMap& codes, const TriangulateOptions& options) {
  ThrowIfInvalid(options, "TriangulateOptions");
  CheckCodeMap(codes, cv::Size(calibration.camera.width, calibration.camera.height));
  ResolveMethod(options.method, codes);
  return Triangulate(calibration, CachedCameraRayTable(calibration.camera), codes, options);
}

cv::Mat CameraRayTable(const LensModel& camera) {
  const std::string violation = camera.Check();
  STRIA_CHECK(violation.empty()) << violation;
  cv::Mat rays(camera.height, camera.width, CV_32FC2);
#pragma omp parallel for schedule(static)
  for (int row = 0; row < camera.height; ++row) {
    cv::Vec2f* out = rays.ptr<cv::Vec2f>(row);
    bool have_start = false;  // each pixel's iteration starts from its left neighbour's solution
    Eigen::Vector2d start;
    for (int col = 0; col < camera.width; ++col) {
      const Eigen::Vector2d distorted((col - camera.cx) / camera.fx, (row - camera.cy) / camera.fy);
      Eigen::Vector2d normalised;
      if (camera.Undistort(distorted, have_start ? start : distorted, &normalised)) {
        out[col] = cv::Vec2f(static_cast<float>(normalised.x()), static_cast<float>(normalised.y()));
        start = normalised;
        have_start = true;
      } else {
        out[col] = cv::Vec2f(kNaN, kNaN);
        have_start = false;
      }
    }
  }
  return rays;
}

cv::Mat CachedCameraRayTable(const LensModel& camera) {
  static std::mutex mutex;
  static LensModel cached_camera;
  static cv::Mat cached_rays;
  const auto same = [](const LensModel& a, const LensModel& b) {
    return a.width == b.width && a.height == b.height && a.fx == b.fx && a.fy == b.fy && a.cx == b.cx &&
           a.cy == b.cy && a.dist == b.dist;
  };
  {
    const std::lock_guard<std::mutex> lock(mutex);
    if (!cached_rays.empty() && same(camera, cached_camera)) return cached_rays;
  }
  cv::Mat rays = CameraRayTable(camera);  // outside the lock: other lenses are not held up
  const std::lock_guard<std::mutex> lock(mutex);
  cached_camera = camera;
  cached_rays = rays;
  return rays;
}

DepthResult Triangulate(const RigCalibration& calibration, const cv::Mat& camera_rays, const CodeMap& codes,
                        const TriangulateOptions& options) {
  ThrowIfInvalid(options, "TriangulateOptions");
  const cv::Size size(calibration.camera.width, calibration.camera.height);
  CheckCodeMap(codes, size);
  STRIA_CHECK(camera_rays.type() == CV_32FC2 && camera_rays.size() == size)
      << "camera_rays must be CameraRayTable(calibration.camera)";
  const Method method = ResolveMethod(options.method, codes);
  const PointTriangulator triangulator(calibration, options);
  const bool use_u = method != Method::kRowPlane;
  const bool use_v = method != Method::kColumnPlane;

  DepthResult result;
  result.depth.create(size, CV_32FC1);
  result.points.create(size, CV_32FC3);
  result.gap.create(size, CV_32FC1);
  result.confidence.create(size, CV_32FC1);
  int num_points = 0;
#pragma omp parallel for num_threads(NumThreads(options.threads)) schedule(dynamic, 8) reduction(+ : num_points)
  for (int row = 0; row < size.height; ++row) {
    const cv::Vec2f* rays = camera_rays.ptr<cv::Vec2f>(row);
    const float* u = use_u ? codes.u.ptr<float>(row) : nullptr;
    const float* v = use_v ? codes.v.ptr<float>(row) : nullptr;
    const float* confidence = codes.confidence.empty() ? nullptr : codes.confidence.ptr<float>(row);
    const uint8_t* label = codes.label.empty() ? nullptr : codes.label.ptr<uint8_t>(row);
    float* depth_out = result.depth.ptr<float>(row);
    cv::Vec3f* point_out = result.points.ptr<cv::Vec3f>(row);
    float* gap_out = result.gap.ptr<float>(row);
    float* confidence_out = result.confidence.ptr<float>(row);
    for (int col = 0; col < size.width; ++col) {
      const float pixel_confidence = confidence != nullptr ? confidence[col] : 1.0f;
      const bool usable = (label == nullptr || label[col] == static_cast<uint8_t>(CodeLabel::kValid)) &&
                          static_cast<double>(pixel_confidence) >= options.min_confidence;
      const TriangulatedPoint point =
          usable ? TriangulatePixel(triangulator, method, rays[col], u != nullptr ? u[col] : kNaN,
                                    v != nullptr ? v[col] : kNaN)
                 : TriangulatedPoint();
      if (point.valid()) {
        const cv::Vec3f xyz(static_cast<float>(point.point.x()), static_cast<float>(point.point.y()),
                            static_cast<float>(point.point.z()));
        point_out[col] = xyz;
        depth_out[col] = xyz[2];
        gap_out[col] = static_cast<float>(point.gap_mm);
        confidence_out[col] = pixel_confidence;
        ++num_points;
      } else {
        point_out[col] = cv::Vec3f(kNaN, kNaN, kNaN);
        depth_out[col] = kNaN;
        gap_out[col] = kNaN;
        confidence_out[col] = 0.0f;
      }
    }
  }
  result.num_points = num_points;
  return result;
}

PointTriangulator::PointTriangulator(const RigCalibration& calibration, const TriangulateOptions& options)
    : projector_(calibration.projector),
      projector_from_camera_rotation_(calibration.projector_from_camera.rotation),
      projector_from_camera_translation_(calibration.projector_from_camera.translation),
      options_(options) {
  ThrowIfInvalid(options, "TriangulateOptions");
  const std::string violation = calibration.Check();
  STRIA_CHECK(violation.empty()) << violation;
  const Rigid3d camera_from_projector = Inverse(calibration.projector_from_camera);
  camera_from_projector_rotation_ = camera_from_projector.rotation;
  projector_centre_ = camera_from_projector.translation;
  min_sin_angle_ = std::sin(options.min_ray_angle_deg * kPi / 180.0);
  start_columns_ = projector_.width / kStartTableStep + 1 + 2 * kStartTableMargin;
  start_rows_ = projector_.height / kStartTableStep + 1 + 2 * kStartTableMargin;
  start_table_.resize(static_cast<size_t>(start_columns_) * static_cast<size_t>(start_rows_));
  for (int row = 0; row < start_rows_; ++row) {
    for (int col = 0; col < start_columns_; ++col) {
      const Eigen::Vector2d pixel((col - kStartTableMargin) * kStartTableStep,
                                  (row - kStartTableMargin) * kStartTableStep);
      Eigen::Vector3d direction;
      const bool converged = projector_.Unproject(pixel, &direction);
      start_table_[static_cast<size_t>(row) * static_cast<size_t>(start_columns_) + static_cast<size_t>(col)] =
          converged ? Eigen::Vector2d(direction.x(), direction.y()) : Eigen::Vector2d::Constant(kNaN);
    }
  }
}

bool PointTriangulator::UnprojectProjector(const Eigen::Vector2d& projector_uv, Eigen::Vector3d* direction) const {
  const Eigen::Vector2d distorted((projector_uv.x() - projector_.cx) / projector_.fx,
                                  (projector_uv.y() - projector_.cy) / projector_.fy);
  const double gx = projector_uv.x() / kStartTableStep + kStartTableMargin;
  const double gy = projector_uv.y() / kStartTableStep + kStartTableMargin;
  Eigen::Vector2d start = distorted;
  if (gx >= 0 && gy >= 0 && gx < start_columns_ - 1 && gy < start_rows_ - 1) {
    const int col = static_cast<int>(gx);
    const int row = static_cast<int>(gy);
    const double fx = gx - col;
    const double fy = gy - row;
    const Eigen::Vector2d* top = &start_table_[static_cast<size_t>(row) * static_cast<size_t>(start_columns_) +
                                               static_cast<size_t>(col)];
    const Eigen::Vector2d* bottom = top + start_columns_;
    const Eigen::Vector2d interpolated =
        (1 - fy) * ((1 - fx) * top[0] + fx * top[1]) + fy * ((1 - fx) * bottom[0] + fx * bottom[1]);
    if (interpolated.allFinite()) start = interpolated;
  }
  Eigen::Vector2d normalised;
  const bool converged = projector_.Undistort(distorted, start, &normalised);
  *direction = Eigen::Vector3d(normalised.x(), normalised.y(), 1);
  return converged;
}

TriangulatedPoint PointTriangulator::RayRay(const Eigen::Vector3d& camera_ray,
                                            const Eigen::Vector2d& projector_uv) const {
  TriangulatedPoint result;
  Eigen::Vector3d projector_direction;
  if (!UnprojectProjector(projector_uv, &projector_direction)) {
    result.status = PointStatus::kNoProjectorRay;
    return result;
  }
  const Eigen::Vector3d& d = camera_ray;
  const Eigen::Vector3d e = camera_from_projector_rotation_ * projector_direction;
  const Eigen::Vector3d normal = d.cross(e);
  const double cross_norm = normal.norm();
  result.ray_angle_rad = std::atan2(cross_norm, d.dot(e));
  if (!(cross_norm >= min_sin_angle_ * d.norm() * e.norm()) || cross_norm == 0) {
    result.status = PointStatus::kNearlyParallel;
    return result;
  }
  // Closest points s d (camera ray) and c + t e (projector ray): the normal equations of |s d - c - t e|².
  const Eigen::Vector3d& c = projector_centre_;
  const double denominator = normal.squaredNorm();
  const double dd = d.dot(d), de = d.dot(e), ee = e.dot(e), dc = d.dot(c), ec = e.dot(c);
  const double s = (ee * dc - de * ec) / denominator;
  const double t = (de * dc - dd * ec) / denominator;
  const Eigen::Vector3d on_camera_ray = s * d;
  const Eigen::Vector3d on_projector_ray = c + t * e;
  result.point = 0.5 * (on_camera_ray + on_projector_ray);
  result.gap_mm = (on_camera_ray - on_projector_ray).norm();
  if (!(s > 0)) {
    result.status = PointStatus::kOutOfDepthRange;
    return result;
  }
  if (!(t > 0)) {
    result.status = PointStatus::kBehindProjector;
    return result;
  }
  if (!(result.gap_mm <= options_.max_gap_mm)) {
    result.status = PointStatus::kLargeGap;
    return result;
  }
  if (!options_.refine_ray_ray) {
    result.status = PointStatus::kValid;
    return Finish(result);
  }
  // The midpoint's foot on the camera ray is s d; Gauss-Newton on the depth parameter from there.
  const Eigen::Vector3d d_in_projector = projector_from_camera_rotation_ * d;
  double lambda = s;
  bool converged = false;
  for (int iteration = 0; iteration < kMaxDepthIterations; ++iteration) {
    Eigen::Vector2d pixel;
    Eigen::Matrix<double, 2, 3> dq_dpoint;
    if (!projector_.Project(lambda * d_in_projector + projector_from_camera_translation_, &pixel, &dq_dpoint)) {
      break;
    }
    const Eigen::Vector2d dq_dlambda = dq_dpoint * d_in_projector;
    const double normal_matrix = dq_dlambda.squaredNorm();
    if (!(normal_matrix > 0)) break;
    const double step = -dq_dlambda.dot(pixel - projector_uv) / normal_matrix;
    lambda += step;
    if (std::abs(step) <= kDepthRelativeTolerance * std::abs(lambda)) {
      converged = true;
      break;
    }
  }
  if (!converged || !(lambda > 0)) {
    result.status = PointStatus::kNotConverged;
    return result;
  }
  result.point = lambda * d;
  result.status = PointStatus::kValid;
  return Finish(result);
}

TriangulatedPoint PointTriangulator::ColumnPlane(const Eigen::Vector3d& camera_ray, double u) const {
  return Plane(camera_ray, 0, u);
}

TriangulatedPoint PointTriangulator::RowPlane(const Eigen::Vector3d& camera_ray, double v) const {
  return Plane(camera_ray, 1, v);
}

TriangulatedPoint PointTriangulator::Plane(const Eigen::Vector3d& camera_ray, int axis, double coordinate) const {
  TriangulatedPoint result;
  const Eigen::Vector3d d_in_projector = projector_from_camera_rotation_ * camera_ray;
  const Eigen::Vector3d& t = projector_from_camera_translation_;
  // Start: the pinhole plane X[axis] = n Z through the projector centre, n the undistorted normalised coordinate.
  const double n = axis == 0 ? (coordinate - projector_.cx) / projector_.fx
                             : (coordinate - projector_.cy) / projector_.fy;
  double lambda = (n * t.z() - t[axis]) / (d_in_projector[axis] - n * d_in_projector.z());
  if (!(lambda > 0) || !std::isfinite(lambda)) return result;  // kNotConverged
  bool converged = false;
  Eigen::Matrix<double, 2, 3> dq_dpoint;
  for (int iteration = 0; iteration < kMaxPlaneIterations; ++iteration) {
    Eigen::Vector2d pixel;
    if (!projector_.Project(lambda * d_in_projector + t, &pixel, &dq_dpoint)) break;
    const double residual = pixel[axis] - coordinate;
    const double slope = dq_dpoint.row(axis).dot(d_in_projector);
    if (!(slope != 0)) break;
    lambda -= residual / slope;
    if (std::abs(residual) <= kPlaneTolerancePx) {
      converged = true;
      break;
    }
  }
  if (!converged || !(lambda > 0)) return result;  // kNotConverged
  result.point = lambda * camera_ray;
  result.gap_mm = 0;
  // The level surface's normal in the camera frame is the gradient of the coordinate with respect to the point.
  const Eigen::Vector3d gradient = projector_from_camera_rotation_.transpose() * dq_dpoint.row(axis).transpose();
  const double sin_angle = std::abs(gradient.dot(camera_ray)) / (gradient.norm() * camera_ray.norm());
  result.ray_angle_rad = std::asin(std::min(1.0, sin_angle));
  if (!(sin_angle >= min_sin_angle_)) {
    result.status = PointStatus::kNearlyParallel;
    return result;
  }
  result.status = PointStatus::kValid;
  return Finish(result);
}

TriangulatedPoint PointTriangulator::Finish(TriangulatedPoint result) const {
  const double z = result.point.z();
  if (!(z >= options_.min_depth_mm && z <= options_.max_depth_mm)) result.status = PointStatus::kOutOfDepthRange;
  return result;
}

}  // namespace stria
