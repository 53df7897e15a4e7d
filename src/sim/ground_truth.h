// Ground truth that the simulated rig writes beside a session, and that evaluations read.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/calibration.h"

namespace stria {

enum class TruthLabel : uint8_t {
  kBackground = 0,  // the camera ray hits nothing
  kShadow = 1,      // the surface is seen but the projector does not light it (occluded, outside its image, or
                    // facing away)
  kLit = 2,         // directly lit by the projector
};

// An analytic description of the scene, for fits against truth.
struct ScenePrimitive {
  std::string kind;                                  // "plane" or "sphere"
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // plane: unit normal, camera frame
  double offset = 0;                                 // plane: normal . x = offset (mm)
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // sphere centre, camera frame (mm)
  double radius = 0;                                 // sphere radius (mm)
  int surface_id = 0;
};

struct GroundTruth {
  std::string scene;   // scene name
  cv::Mat u, v;        // CV_32FC1 projector coordinates of the surface point seen by each camera pixel's centre;
                       // NaN where background
  cv::Mat depth;       // CV_32FC1 Z in the camera frame, mm; NaN where background
  cv::Mat normal;      // CV_32FC3 unit surface normal in the camera frame; NaN where background
  cv::Mat label;       // CV_8UC1 TruthLabel
  cv::Mat surface_id;  // CV_16UC1 which surface (0 background, then scene order)
  cv::Mat mixed;       // CV_8UC1: 1 where the pixel's area (the rays traced over it) sees more than one surface, or
                       // lit and unlit parts: an edge or shadow-boundary pixel whose value mixes two surfaces; 0
                       // elsewhere. All 0 at supersampling 1. Evaluations leave mixed pixels out of per-pixel accuracy.
  std::vector<ScenePrimitive> primitives;  // the analytic surfaces of the scene (empty for meshes)
  RigCalibration calibration;              // the rig's exact calibration
};

// Writes truth into `folder`, creating it: u.tiff, v.tiff, depth.tiff (float32), normal.tiff (3-channel float32,
// LZW: OpenCV's default for 3-channel float TIFF is lossy), label.png (8 bit), surface_id.png (16 bit),
// scene.yaml (`scene: <name>` and `primitives:`, a list of {kind: plane, surface_id, normal: [x, y, z], offset} or
// {kind: sphere, surface_id, center: [x, y, z], radius}, doubles written to round-trip) and calibration.yaml
// (WriteCalibration). Maps of different sizes or types are a caller bug (InternalError).
// ReadGroundTruth throws InputError naming the missing or malformed file (wrong type or size, unknown label,
// missing key, a calibration whose camera size differs from the maps').
void WriteGroundTruth(const std::string& folder, const GroundTruth& truth);
GroundTruth ReadGroundTruth(const std::string& folder);

}  // namespace stria
