// Test inputs for fusion, made through the simulated rig's public API (used by tests and the benchmark only):
// the Stanford bunny turned on a virtual turntable, each view rendered by its own SimRig from the bunny written in
// that view's camera axes, with the true camera_from_turntable of every view.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "fuse/fuse.h"
#include "geometry/calibration.h"
#include "geometry/mesh.h"

namespace stria {

struct TurntableSceneOptions {
  double rig_scale = 0.4;       // ScaledSimCalibration scale (1 = the full 1280x1024 rig)
  bool lens_distortion = true;  // false: the camera without distortion (for pinhole-only fusers: Open3D)
  int views = 12;               // evenly spaced turntable angles
  double object_size_mm = 100;  // the bunny's largest extent
  double distance_mm = 500;     // from the camera to the object's centre
  double elevation_deg = 20;    // the camera looks down on the turntable by this much
  // Truth depth with Gaussian noise of this sigma along the ray (mm); pixels the projector does not light are
  // dropped (they would not decode).
  double depth_noise_mm = 0.05;
  uint64_t seed = 5;
  std::string work_folder;  // where the per-view meshes are written (required)
};

struct TurntableScene {
  RigCalibration rig;
  TriangleMesh object;                 // the bunny in the turntable frame (the ground truth)
  std::vector<FuseView> views;         // points and confidence per view, with the true poses
  std::vector<cv::Mat> truth_points;   // the noiseless points of each view (camera frame), NaN where none
};

TurntableScene MakeTurntableScene(const TurntableSceneOptions& options);

// DTU-style figures of a model against the truth mesh on the truth's observed part (truth samples within
// `observed_mm` of a noiseless input point of some view): accuracy = mean model-vertex -> truth distance (over
// model vertices within 5 mm of the observed truth), completeness = mean observed-truth -> model distance,
// F-score at tau.
struct ModelScore {
  double accuracy_mm = 0;
  double accuracy_median_mm = 0, accuracy_p90_mm = 0;
  double completeness_mm = 0;
  double precision = 0, recall = 0, fscore = 0;
  double observed_fraction = 0;  // of the truth's samples
  double fill_accuracy_mm = 0;   // mean distance of the hole filling's vertices to the truth
  double measured_vertex_fraction = 0;
};
// With `vertex_observed` (FuseResult::vertex_observed), accuracy and precision use the measured vertices only
// (the hole filling's are scored apart, in fill_accuracy_mm); without, the vertices whose nearest truth sample is
// observed.
ModelScore ScoreModel(const TriangleMesh& model, const TurntableScene& scene, double tau_mm, double observed_mm,
                      int truth_samples, const std::vector<uint8_t>* vertex_observed = nullptr);

}  // namespace stria
