// Camera pixels with projector coordinates -> 3-D points in the camera frame, with both lenses' distortion.
//
// Column and row codes: ray-ray. The camera ray through the pixel and the projector ray through the undistorted
// (u, v) are intersected in the least-squares sense; the length of the shortest segment between them is the
// triangulation gap, a consistency check. The camera pixel is exact (a pixel centre) and (u, v) is the noisy
// measurement, so by default the point is then moved along the camera ray to the depth whose projection into the
// projector is nearest (u, v) (Gauss-Newton in depth, started from the midpoint of the shortest segment); with
// refine_ray_ray = false the point is that midpoint.
// Column codes only (or row codes only): ray-"plane". The depth along the camera ray is solved so that the point
// projects to projector column u (row v): Newton on the exact distorted projection, so a distorted projector's
// curved column surfaces are handled; the gap is 0.
//
// All positions in mm in the camera frame; depth is Z in the camera frame (docs/conventions.md).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "decode/code_map.h"
#include "geometry/calibration.h"

namespace stria {

struct TriangulateOptions {
  enum class Method { kAuto, kRayRay, kColumnPlane, kRowPlane };
  Method method = Method::kAuto;  // kAuto: ray-ray when u and v are both present, else the plane of the axis
  double min_depth_mm = 1.0;      // points nearer than this (or behind the camera) are dropped
  double max_depth_mm = 1e5;
  double max_gap_mm = 2.0;        // ray-ray: points whose rays miss each other by more are dropped
  double min_confidence = 0.0;    // CodeMap confidence below this is dropped
  // Rays closer to parallel than this are dropped (ill-conditioned). Ray-ray: the angle between the two rays;
  // plane methods: the angle between the camera ray and the projector's column (row) surface at the point.
  double min_ray_angle_deg = 1.0;
  // Ray-ray: move the midpoint along the camera ray to the depth that best reprojects to (u, v) in the
  // projector (the maximum-likelihood point when only (u, v) is noisy); false keeps the midpoint.
  bool refine_ray_ray = true;
  int threads = 0;                // 0 = all cores

  std::string Check() const;
};

// Organised output: one entry per camera pixel.
struct DepthResult {
  cv::Mat depth;       // CV_32FC1, Z in the camera frame, mm; NaN where no point
  cv::Mat points;      // CV_32FC3, (X, Y, Z) in the camera frame, mm; NaN where no point
  cv::Mat gap;         // CV_32FC1, ray-ray gap in mm (0 for plane methods); NaN where no point
  cv::Mat confidence;  // CV_32FC1, copied from the CodeMap; 0 where no point
  int num_points = 0;
};

// Triangulates every valid pixel of `codes` against `calibration`. A pixel yields a point when its label is
// kValid (an empty label map counts as all valid), its confidence is >= min_confidence (an empty confidence map
// counts as 1), the coordinates the method needs are finite, and the point passes the options' filters.
// Throws InputError when the calibration's camera size differs from the code map's, when the options are
// invalid, or when the method needs an axis the code map lacks (ray-ray needs u and v).
DepthResult Triangulate(const RigCalibration& calibration, const CodeMap& codes,
                        const TriangulateOptions& options = {});

// Precomputed undistorted camera ray directions (x, y) with z = 1, CV_32FC2 of the camera's size: the part of the
// work that depends on the calibration only. Entries are NaN where the undistortion did not converge.
cv::Mat CameraRayTable(const LensModel& camera);
// CameraRayTable of the most recent camera lens asked for, kept for the process (thread-safe; another lens
// replaces it). The returned matrix shares the cached data: treat it as read-only. Triangulate(calibration, codes,
// options) uses it, so the views of a scan with one calibration build the table once.
cv::Mat CachedCameraRayTable(const LensModel& camera);

// As above with `camera_rays` = CameraRayTable(calibration.camera), built by the caller (only its size and type
// are checked).
DepthResult Triangulate(const RigCalibration& calibration, const cv::Mat& camera_rays, const CodeMap& codes,
                        const TriangulateOptions& options);

// Writes the valid points as a binary little-endian PLY: x y z (float32, mm), red green blue (uint8, from
// `colour`, CV_8UC1/CV_8UC3/CV_16UC1/CV_16UC3 of the camera's size, or white where empty), confidence (float32).
// Grey is replicated to the three channels, 16-bit values are scaled by >> 8, BGR becomes red green blue. The
// header carries "comment frame camera, units mm". Written atomically; throws InputError when it cannot be.
void WriteCloudPly(const std::string& path, const DepthResult& result, const cv::Mat& colour);

// ---- The per-point kernel (what Triangulate applies to every pixel), in double precision. ----

// Why a point was kept or dropped.
enum class PointStatus : uint8_t {
  kValid = 0,
  kNoProjectorRay,    // the projector coordinate could not be undistorted
  kNearlyParallel,    // below min_ray_angle_deg
  kBehindProjector,   // the rays meet behind the projector
  kLargeGap,          // ray-ray gap above max_gap_mm
  kNotConverged,      // the depth iteration did not converge
  kOutOfDepthRange,   // Z outside [min_depth_mm, max_depth_mm] (or behind the camera)
};

struct TriangulatedPoint {
  PointStatus status = PointStatus::kNotConverged;
  Eigen::Vector3d point = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());  // camera frame, mm
  double gap_mm = std::numeric_limits<double>::quiet_NaN();  // ray-ray gap; 0 for the plane methods
  double ray_angle_rad = std::numeric_limits<double>::quiet_NaN();  // the angle compared with min_ray_angle_deg

  bool valid() const { return status == PointStatus::kValid; }
};

// Holds a rig and the options' filters (all but min_confidence, which applies to the CodeMap); const and
// thread-safe. `camera_ray` is an undistorted camera ray direction (x, y, 1), as in CameraRayTable or
// LensModel::Unproject. A dropped point keeps what was computed before it was dropped (e.g. the point and gap of
// a kLargeGap or kOutOfDepthRange point), NaN for what was not.
class PointTriangulator {
 public:
  // Throws InputError when the options are invalid.
  PointTriangulator(const RigCalibration& calibration, const TriangulateOptions& options);

  // Ray-ray with the projector measurement (u, v) in projector pixels.
  TriangulatedPoint RayRay(const Eigen::Vector3d& camera_ray, const Eigen::Vector2d& projector_uv) const;
  // Ray-plane with the projector column u (ColumnPlane) or row v (RowPlane), projector pixels.
  TriangulatedPoint ColumnPlane(const Eigen::Vector3d& camera_ray, double u) const;
  TriangulatedPoint RowPlane(const Eigen::Vector3d& camera_ray, double v) const;

 private:
  TriangulatedPoint Plane(const Eigen::Vector3d& camera_ray, int axis, double coordinate) const;
  TriangulatedPoint Finish(TriangulatedPoint result) const;  // the depth-range filter

  // The projector ray through (u, v): LensModel::Unproject started from start_table_ (undistorted normalised
  // coordinates on a grid of kStartTableStep projector pixels, bilinearly interpolated), so the iteration needs
  // one or two steps instead of five or more; the same tolerance and result.
  bool UnprojectProjector(const Eigen::Vector2d& projector_uv, Eigen::Vector3d* direction) const;

  LensModel projector_;
  std::vector<Eigen::Vector2d> start_table_;  // row-major, start_columns_ per row; NaN where not converged
  int start_columns_ = 0;
  int start_rows_ = 0;
  Eigen::Matrix3d projector_from_camera_rotation_;
  Eigen::Vector3d projector_from_camera_translation_;
  Eigen::Matrix3d camera_from_projector_rotation_;
  Eigen::Vector3d projector_centre_;  // in the camera frame
  TriangulateOptions options_;
  double min_sin_angle_;
};

}  // namespace stria
