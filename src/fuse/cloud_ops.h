// The point side of fusion, done in PCL (only in cloud_ops.cc): per-view filtering and normals, transforms that
// carry the normals, voxel thinning that cannot overflow, registration refined by point-to-plane ICP, and
// point-to-mesh distances. Every function takes and returns Stria types; all lengths in mm.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/lens_model.h"
#include "geometry/mesh.h"
#include "geometry/rigid3.h"
#include "geometry/turntable.h"

namespace stria {

// Points with unit normals and a fusion weight, all in one frame (said by whoever holds it).
struct OrientedCloud {
  std::vector<Eigen::Vector3f> points;   // mm
  std::vector<Eigen::Vector3f> normals;  // unit
  std::vector<float> weights;            // >= 0, the TSDF weight of the point (confidence x cos of view angle)
  size_t size() const { return points.size(); }
  void Append(const OrientedCloud& other);
};

// Moves the cloud from frame a to frame b: points by b_from_a, normals by its rotation only (so a normal that
// faced the sensor in a faces the sensor's image in b; PCL's transformPointCloud keeps sensor_origin_ untransformed,
// and re-estimating normals after a transform would orient them toward the wrong viewpoint).
OrientedCloud TransformCloud(const OrientedCloud& cloud_in_a, const Rigid3d& b_from_a);

struct ViewFilterOptions {
  // Depth edges: a pixel whose 4-neighbour differs in depth by more than max_depth_jump_mm +
  // max_depth_jump_ratio * depth, or is missing, is an edge; every pixel within edge_erosion_px (Chebyshev
  // distance) of an edge is dropped. This removes mixed pixels, which lie between the two surfaces.
  double max_depth_jump_mm = 1.0;
  double max_depth_jump_ratio = 0.002;
  int edge_erosion_px = 1;
  double min_confidence = 0.0;  // points below this confidence are dropped
  // Statistical outliers (pcl::StatisticalOutlierRemoval): a point whose mean distance to its k nearest
  // neighbours exceeds the mean of all such distances by outlier_stddev standard deviations is dropped.
  int outlier_neighbours = 16;  // k; 0 turns the step off
  double outlier_stddev = 3.0;
  // Normals by PCA over the k nearest neighbours (pcl::NormalEstimationOMP) in the camera frame, oriented toward
  // the camera's centre (the origin of that frame).
  int normal_neighbours = 16;
  // Points seen at a grazing angle (normal more than this from the line of sight) are dropped: their depth is the
  // least reliable and they fatten the surface.
  double max_view_angle_deg = 80;
  int threads = 0;  // 0 = all cores
  std::string Check() const;
};

struct ViewFilterStats {
  int input_points = 0;
  int outside_box = 0;       // beyond the working box (backdrop, turntable, floor)
  int low_confidence = 0;
  int edges = 0;             // depth edges and mixed pixels
  int outliers = 0;          // statistical outliers
  int grazing = 0;
  int kept = 0;
};

// A view after filtering, organised like its depth map.
struct FilteredView {
  // CV_32FC1, Z in the camera frame (mm): the surface where weight > 0; where weight is 0, a depth the line of
  // sight is known empty up to (points outside the box; edge pixels, at the least depth within edge_erosion_px + 1
  // of them); NaN where the pixel proves nothing (undecoded, low confidence, outliers, grazing).
  cv::Mat depth;
  cv::Mat weight;       // CV_32FC1, the point's weight, 0 where none
  cv::Mat normals;      // CV_32FC3, unit normal facing the camera where weight > 0, NaN elsewhere
  OrientedCloud cloud;  // the surviving points, camera frame, normals facing the camera
  ViewFilterStats stats;
};

// Filters one view's organised points (CV_32FC3, camera frame, NaN where none; DepthResult::points) with its
// confidence (CV_32FC1 of the same size, or empty for all 1). Points outside the axis-aligned box
// [box_min, box_max] given in the turntable frame (camera_from_turntable maps it into the camera) are dropped
// first; pass an empty box (box_min > box_max) for no crop. Bad sizes or types are a caller bug.
FilteredView FilterView(const cv::Mat& points, const cv::Mat& confidence, const Rigid3d& camera_from_turntable,
                        const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max,
                        const ViewFilterOptions& options);

// Keeps one point per occupied voxel of side leaf_mm (the centroid of its points, the mean normal renormalised,
// the mean weight): pcl::VoxelGrid. PCL's VoxelGrid refuses (and returns the input unchanged, with only a
// warning) when the grid's voxel count over the cloud's bounds exceeds 2^31; here the cloud is split into slabs
// that fit and each is thinned on its own, so any leaf size works. Voxels are aligned to multiples of leaf_mm.
OrientedCloud VoxelDownsample(const OrientedCloud& cloud, double leaf_mm);

// How RegisterViews refines the poses (docs/fusion.md, *Registration*).
enum class RegistrationModel {
  kIcp,        // free 6-DOF point-to-plane ICP per view (pcl::IterativeClosestPointWithNormals)
  kTurntable,  // one turntable axis (direction and point) and one angle per view, refined jointly over all views
               // (point-to-plane Gauss-Newton with Levenberg-Marquardt damping); the poses stay a turntable's
};

struct RegisterOptions {
  RegistrationModel model = RegistrationModel::kIcp;
  int turntable_iterations = 5;  // kTurntable: Gauss-Newton steps per round (per set of correspondences)
  double leaf_mm = 1.0;  // clouds are thinned to this voxel size for ICP
  // Correspondences farther apart than this are rejected (PCL's default is no rejection at all). The distance
  // shrinks geometrically from max_correspondence_mm in the first round to final_correspondence_mm in the last.
  double max_correspondence_mm = 5.0;
  double final_correspondence_mm = 1.0;
  // Before the rounds, the views are added one by one from the reference, each registered to the union of those
  // already registered (nearest camera first); off = every view starts at its given pose.
  bool grow_from_reference = true;
  int rounds = 10;           // at most this many passes over all views
  double convergence_mm = 0.005;  // a pass (after the first) that moves no view's points by more ends the passes
  int max_iterations = 50;   // per view and round (PCL's default of 10 stops far from convergence)
  double transformation_epsilon = 1e-10;  // PCL's convergence test on the squared change of the transform
  int reference_view = 0;    // held fixed: it anchors the turntable frame
  std::string Check() const;
};

struct RegisterResult {
  std::vector<Rigid3d> camera_from_turntable;  // refined, per view
  std::vector<double> rms_mm;                  // final point-to-point RMS of each view's correspondences (0 for the reference)
  std::vector<int> correspondences;            // points of each view within final_correspondence_mm of the others
  int rounds_run = 0;                          // passes over all views made before convergence
  // kTurntable: the refined axis (camera frame) and each view's angle; camera_from_turntable[k] is
  // CameraFromTurntable(axis, turntable_deg[k]).
  TurntableAxis axis;
  std::vector<double> turntable_deg;
};

// Refines the poses of views whose clouds (camera frame, normals facing the camera) start at
// `initial_camera_from_turntable` (from the turntable angles) with pcl::IterativeClosestPointWithNormals
// (point-to-plane): first grown from the reference view (each view, nearest camera first, registered to the union
// of the views registered before it), then refined in rounds (every view but the reference to the union of all
// the others) with a shrinking correspondence distance until no view moves by more than convergence_mm.
// Throws InputError when a cloud is empty or the options are invalid.
//
// With RegistrationModel::kTurntable the poses are a turntable's instead: the initial poses give the axis (the
// mean of their turntable z axes in the camera frame; the mean of their origins, which lie on it) and each view's
// angle (about it, from CameraFromTurntable's frame at angle 0); then rounds of correspondences (every view's
// thinned points to the nearest point of the other views within the round's distance, shrinking as above) and
// turntable_iterations damped Gauss-Newton steps on the sum of squared point-to-plane distances over all views
// at once, in 4 + (views - 1) unknowns: the axis direction (2), the axis point across the axis (2; along the axis
// it only names the frame's origin) and the angles of all views but the reference (its angle fixes the frame's
// turn about the axis). Rounds end as for ICP.
RegisterResult RegisterViews(const std::vector<OrientedCloud>& clouds_in_camera,
                             const std::vector<Rigid3d>& initial_camera_from_turntable,
                             const RegisterOptions& options = {});

// The distance (mm) of each point to the nearest point of the mesh's surface (exact point-to-triangle distance
// over the triangles whose centroids are nearest, found with a k-d tree). The mesh must have faces.
std::vector<double> PointToMeshDistances(const std::vector<Eigen::Vector3d>& points, const TriangleMesh& mesh);

// The distance (mm) of each query point to the nearest reference point (k-d tree); +inf when reference is empty.
std::vector<double> NearestPointDistances(const std::vector<Eigen::Vector3d>& queries,
                                          const std::vector<Eigen::Vector3d>& reference);

// `count` points spread uniformly over the mesh's area (deterministic for a seed).
std::vector<Eigen::Vector3d> SampleMeshSurface(const TriangleMesh& mesh, int count, uint64_t seed);

// Writes the cloud as a binary PCD v0.7 (x y z normal_x normal_y normal_z curvature, curvature holding the weight;
// pcl::io::loadPCDFile reads it), atomically; little-endian hosts only, like PCL's own binary PCD. Throws InputError when the file cannot be written.
void WriteCloudPcd(const std::string& path, const OrientedCloud& cloud);
// Writes the cloud as a binary little-endian PLY (x y z nx ny nz weight, float32), atomically; `frame` goes into
// a header comment ("comment frame <frame>, units mm").
void WriteOrientedCloudPly(const std::string& path, const OrientedCloud& cloud, const std::string& frame);

}  // namespace stria
