// Camera pixels with projector coordinates -> 3-D points in the camera frame, with both lenses' distortion.
//
// Column and row codes: ray-ray. The camera ray through the pixel and the projector ray through (u, v) are
// intersected in the least-squares sense (midpoint of the shortest segment); the segment's length is the
// triangulation gap, a consistency check. Column codes only: ray-"plane". The depth along the camera ray is
// solved so that the point projects to projector column u (Newton on the exact distorted projection, so a
// distorted projector's curved column surfaces are handled), and the gap is 0.
#pragma once

#include <string>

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
  double min_ray_angle_deg = 1.0; // rays closer to parallel than this are dropped (ill-conditioned)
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

// Triangulates every valid pixel of `codes` against `calibration` (camera image size must equal the code map's).
DepthResult Triangulate(const RigCalibration& calibration, const CodeMap& codes,
                        const TriangulateOptions& options = {});

// Precomputed undistorted camera ray directions (z = 1), CV_32FC2 of the camera's size: the part of the work that
// depends on the calibration only; Triangulate builds it once per call, callers scanning many times may reuse it.
cv::Mat CameraRayTable(const LensModel& camera);

DepthResult Triangulate(const RigCalibration& calibration, const cv::Mat& camera_rays, const CodeMap& codes,
                        const TriangulateOptions& options);

// Writes the valid points as a binary little-endian PLY: x y z (float32, mm), red green blue (uint8, from
// `colour`, CV_8UC1/CV_8UC3/CV_16UC1/CV_16UC3 of the camera's size, or white where empty), confidence (float32).
void WriteCloudPly(const std::string& path, const DepthResult& result, const cv::Mat& colour);

}  // namespace stria
