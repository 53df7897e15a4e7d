// The simulated rig: a camera and a projector with exact, known lenses and pose, looking at a scene of known
// geometry. Every camera pixel's ray (supersampled over the pixel's area) hits the scene; a hit point is lit by
// the projector's pattern when the projector sees it (shadows and occlusion are real), with albedo, ambient
// light, projector and camera defocus, camera gamma, Gaussian sensor noise and 8/16-bit quantisation.
// It is the test bed of every later stage: each writes its result against SimRig::truth().
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "geometry/calibration.h"
#include "geometry/mesh.h"
#include "pattern/pattern_sequence.h"
#include "sim/ground_truth.h"

namespace stria {

struct SimSceneOptions {
  // "plane", "sphere", "box", "step", "vgroove", "bunny" (Debian glmark2-data's bunny.obj), or "mesh".
  std::string name = "plane";
  std::string mesh_path;     // for "mesh" (PLY, OBJ or STL); for "bunny", overrides the Debian path
  double mesh_scale = 0;     // mm per mesh unit; 0 = scale the mesh so its largest extent is size_mm
  double distance_mm = 500;  // depth of the scene's centre on the camera's optical axis
  double size_mm = 0;        // the object's characteristic size; 0 = the scene's default
  double albedo = 0.8;       // Lambertian reflectance of the object, in (0, 1]
  bool backdrop = true;      // a flat wall behind objects (sphere, box, bunny, mesh), so shadows are visible
  double backdrop_distance_mm = 150;  // behind the object's centre
  double backdrop_albedo = 0.6;

  std::string Check() const;
};

struct SimPhotometryOptions {
  double projector_intensity = 0.8;  // a white projector pixel on an albedo-1 surface facing it, fraction of full scale
  double ambient = 0.10;             // ambient light on an albedo-1 surface, fraction of full scale
  double noise_sigma = 0.01;         // Gaussian sensor noise, fraction of full scale
  double camera_gamma = 1.0;         // output = linear^(1/gamma)
  double projector_defocus_px = 0.6; // Gaussian blur sigma of the projected image, projector pixels
  double camera_defocus_px = 0.0;    // Gaussian blur sigma of the camera image, camera pixels
  int bit_depth = 8;                 // 8 or 16
  int supersampling = 2;             // rays per pixel per axis (2 = 4 rays a pixel)

  std::string Check() const;
};

struct SimRigOptions {
  RigCalibration rig;  // default: DefaultSimCalibration()
  SimSceneOptions scene;
  SimPhotometryOptions photometry;
  uint64_t seed = 1;   // the noise of frame k is drawn from seed and k
  int threads = 0;     // 0 = all cores

  SimRigOptions();
  std::string Check() const;
};

// Camera 1280x1024 (f 1800 px, mild distortion), projector 1024x768 (f 1500 px, mild distortion), the projector
// 200 mm to the camera's right, toed in to meet the camera's axis at 500 mm.
RigCalibration DefaultSimCalibration();

class SimRig {
 public:
  // Builds the scene and casts every ray once. Throws InputError for a bad mesh path or options.
  explicit SimRig(const SimRigOptions& options);

  const SimRigOptions& options() const { return options_; }
  const GroundTruth& truth() const { return truth_; }
  // The scene in the camera frame, in mm (analytic spheres tessellated finely for output).
  const TriangleMesh& scene_mesh() const { return scene_mesh_; }

  // The camera image of the scene under `projector_image` (CV_8UC1 of the projector's size, or empty for
  // projector off): CV_8UC1 or CV_16UC1. `frame_index` selects the noise draw.
  cv::Mat Render(const cv::Mat& projector_image, int frame_index) const;

 private:
  struct Sample;  // one ray's hit: projector coordinate, shading factors
  SimRigOptions options_;
  GroundTruth truth_;
  TriangleMesh scene_mesh_;
  std::vector<float> samples_;  // per camera pixel and subsample: proj u, v, lit gain, ambient gain
};

// Renders every pattern of `patterns` and writes a session to `folder` (capture/session.h) with ground_truth/:
// u.tiff, v.tiff, depth.tiff, normal.tiff, label.png, scene.ply, scene.yaml, calibration.yaml.
void SimulateSession(const SimRigOptions& options, const PatternSequenceSpec& patterns, const std::string& folder,
                     bool overwrite = false);

}  // namespace stria
