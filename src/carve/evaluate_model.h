// Evaluation of a 3D model against the true object (docs/carving.md "Evaluation"): DTU-style accuracy and
// completeness from point samples of the two surfaces, F-score at tau and Chamfer distance, split into the
// observed and unobserved parts of the truth; and the carve's containment of the true surface and its IoU with
// the true solid. Everything in the turntable frame, mm. No PCL: nearest neighbours come from a bounding-box
// tree (box_tree.h).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "carve/box_tree.h"
#include "carve/carve.h"
#include "geometry/lens_model.h"
#include "geometry/mesh.h"
#include "geometry/rigid3.h"

namespace stria {

// Area-uniform random samples of a mesh's surface: round(area / spacing²) points (at least one per mesh with
// area), the same for the same seed.
std::vector<Eigen::Vector3d> SampleSurface(const TriangleMesh& mesh, double spacing_mm, uint64_t seed = 1);

// Nearest neighbours among fixed points, exact, by a bounding-box tree (box_tree.h): about log(n) per query
// whatever the search radius.
class PointIndex {
 public:
  explicit PointIndex(const std::vector<Eigen::Vector3d>& points);
  // The index of the point nearest to `query` within `max_distance_mm` (its distance in *distance), or -1 when
  // there is none that near.
  int Nearest(const Eigen::Vector3d& query, double max_distance_mm, double* distance) const;

 private:
  std::vector<Eigen::Vector3d> points_;
  BoxTree tree_;
};

// Nearest points on a triangle mesh's surface: exact point-triangle distances (Ericson's closest point) over a
// bounding-box tree of the triangles. Keeps a copy of the vertices.
class TriangleIndex {
 public:
  explicit TriangleIndex(const TriangleMesh& mesh);
  // The distance from `query` to the surface when it is within `max_distance_mm`; -1 otherwise.
  double Distance(const Eigen::Vector3d& query, double max_distance_mm) const;
  // The nearest triangle (index into the mesh's faces) within `max_distance_mm`, or -1; with its closest point
  // and distance (either may be null).
  int Nearest(const Eigen::Vector3d& query, double max_distance_mm, Eigen::Vector3d* closest,
              double* distance) const;

 private:
  std::vector<Eigen::Vector3d> corners_;  // three per triangle
  BoxTree tree_;
};

// The exact closest point of triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5; a degenerate
// triangle gives its nearest corner).
Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c);

// The truth one view saw, for the observed / unobserved split.
struct TruthView {
  Rigid3d camera_from_turntable;
  cv::Mat depth;  // CV_32FC1 true camera Z, mm, NaN where background (GroundTruth::depth)
  cv::Mat label;  // CV_8UC1 TruthLabel: 2 = lit (GroundTruth::label)
};

// Per sample: 1 when some view saw it lit. A sample counts as seen by a view when the view's truth depth,
// interpolated bilinearly at the sample's pixel from lit pixels only, is within tolerance of the sample's depth:
// 0.2 mm plus 3 pixel footprints (3 Z / fx), for the depth change across a pixel on slanted surfaces.
std::vector<uint8_t> ObservedSamples(const std::vector<Eigen::Vector3d>& samples, const LensModel& camera,
                                     const std::vector<TruthView>& views);

struct ModelEvaluationOptions {
  double sample_spacing_mm = 0.2;  // spacing of the surface samples of model and truth
  double tau_mm = 0.25;            // F-score threshold
  double max_distance_mm = 20;     // distances are capped here (DTU's outlier cap)
  uint64_t seed = 1;               // of the samples

  std::string Check() const;
};

struct DistanceSummary {
  int64_t count = 0;
  double mean_mm = 0;       // NaN when count is 0
  double within_tau = 0;    // share of distances <= tau (NaN when count is 0)
};

struct ModelMetrics {
  int64_t model_samples = 0, truth_samples = 0, truth_observed_samples = 0;
  DistanceSummary accuracy;                // model -> truth, all model samples
  DistanceSummary accuracy_observed;       // model samples whose nearest truth sample is observed
  DistanceSummary accuracy_unobserved;
  DistanceSummary completeness;            // truth -> model, all truth samples
  DistanceSummary completeness_observed;   // observed truth samples
  DistanceSummary completeness_unobserved;
  double chamfer_mm = 0;        // (accuracy + completeness) / 2, DTU's "overall"
  double fscore = 0;            // 2 P R / (P + R), P = accuracy.within_tau, R = completeness.within_tau
  double fscore_observed = 0;   // from accuracy_observed and completeness_observed
};

// Compares a model with the truth (both meshes in the turntable frame): accuracy from samples of the model to the
// truth's triangles, completeness from samples of the truth to the model's triangles (exact point-triangle
// distances, so the sampling adds no bias). `truth_observed` holds one flag per
// truth sample, in the order of TruthSamples(truth, options) (e.g. ObservedSamples(TruthSamples(...), ...)), or is
// empty (then every sample counts as observed). An empty model is an InputError.
ModelMetrics EvaluateModel(const TriangleMesh& model, const TriangleMesh& truth,
                           const std::vector<uint8_t>& truth_observed, const ModelEvaluationOptions& options);

// The truth samples EvaluateModel scores (SampleSurface(truth, sample_spacing_mm, seed + 1); the model's use
// `seed`): flag these for its `truth_observed`.
std::vector<Eigen::Vector3d> TruthSamples(const TriangleMesh& truth, const ModelEvaluationOptions& options);

// Which voxel centres of `grid` lie inside the closed mesh (parity of crossings along +z; the lines are offset
// by 1e-7 voxel to miss edges and vertices): the true solid on the carve's grid.
std::vector<uint8_t> SolidVoxels(const VoxelGrid& grid, const TriangleMesh& closed_mesh);

struct CarveMetrics {
  int64_t truth_samples = 0;
  int64_t samples_outside = 0;  // true surface samples in carved (empty) voxels or outside the box
  double containment = 0;       // 1 - samples_outside / truth_samples: must be 1
  double carve_volume_mm3 = 0;  // unknown voxels
  double solid_volume_mm3 = 0;  // voxels whose centre is inside the true solid
  double iou = 0;               // |carve ∩ solid| / |carve ∪ solid|, over voxels
};

// The carve (`states` on `grid`) against the true surface samples and the true solid (SolidVoxels).
CarveMetrics EvaluateCarve(const VoxelGrid& grid, const std::vector<VoxelState>& states,
                           const std::vector<Eigen::Vector3d>& truth_samples, const std::vector<uint8_t>& solid);

}  // namespace stria
