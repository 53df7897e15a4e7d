// Fusion of a turntable scan's views into one model in the turntable frame: per-view filtering and normals,
// registration refined from the turntable poses, a TSDF inside the working box (and the carve, when given) with
// hole filling, and a watertight manifold mesh. docs/fusion.md explains the choices and their measured numbers.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "fuse/cloud_ops.h"
#include "fuse/mesh_export.h"
#include "fuse/tsdf.h"
#include "geometry/lens_model.h"
#include "geometry/mesh.h"
#include "geometry/rigid3.h"

namespace stria {

// One view as fusion takes it.
struct FuseView {
  std::string name;    // how messages name the view ("view 3", or its folder)
  cv::Mat points;      // CV_32FC3 organised points in the camera frame, mm, NaN where none (DepthResult::points)
  cv::Mat confidence;  // CV_32FC1 of the same size, or empty (all 1)
  bool has_pose = false;
  Rigid3d camera_from_turntable;  // from the turntable angle (or the simulator); refined by registration
};

struct FuseOptions {
  ViewFilterOptions filter;
  bool skip_registration = false;  // trust the poses as given (known poses)
  RegisterOptions registration;
  TsdfOptions tsdf;
  // The working box in the turntable frame: points outside it are cropped (they only prove free space); both
  // zero = no crop. The volume covers the filtered points' bounds plus box_margin_mm, inside the box.
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero();
  Eigen::Vector3d box_max = Eigen::Vector3d::Zero();
  double box_margin_mm = 5;
  double cloud_leaf_mm = 0.25;  // voxel size of the fused cloud written beside the mesh
  std::string Check() const;
};

struct FuseStageTime {
  std::string name;
  double seconds = 0;
};

struct FuseResult {
  TriangleMesh mesh;                           // turntable frame, watertight when topology says so
  std::vector<uint8_t> vertex_observed;        // per mesh vertex: 1 on the measured surface, 0 on the hole filling
  OrientedCloud cloud;                         // all views' filtered points, registered and thinned, turntable frame
  std::vector<Rigid3d> camera_from_turntable;  // the poses used (refined unless skip_registration)
  std::vector<ViewFilterStats> view_stats;
  RegisterResult registration;                 // empty when skipped
  TsdfStats tsdf;
  MeshTopology topology;
  Eigen::Vector3d box_min = Eigen::Vector3d::Zero(), box_max = Eigen::Vector3d::Zero();  // of the volume
  std::vector<FuseStageTime> stages;
  // A few lines for the terminal: views and points, registration residuals, mesh size and topology, times.
  std::string BriefReport() const;
};

// The hole filling's bound built from the poses the registration settled on (FuseResult::camera_from_turntable, one
// per view): a carve must be made from the same poses as the TSDF, or the two disagree by the registration's
// correction.
using CarveFromPoses = std::function<CarveContains(const std::vector<Rigid3d>& camera_from_turntable)>;

// Filters every view, registers them (unless skipped), fuses them and extracts the mesh. The TSDF's carve is
// `carve_from_poses` called once after the registration when given, else `carve`. Throws InputError naming the
// view when a view has no pose or no point survives its filtering, and for invalid options.
FuseResult Fuse(const LensModel& camera, const std::vector<FuseView>& views, const FuseOptions& options = {},
                const CarveContains& carve = {}, const CarveFromPoses& carve_from_poses = {});

// Writes into `folder` (created): mesh.ply, mesh.stl, mesh.obj, cloud.ply, cloud.pcd (turntable frame) and
// fuse.json (options in brief, poses, per-view statistics, topology, times). Throws InputError when a file cannot
// be written.
void WriteFuseOutputs(const std::string& folder, const FuseResult& result);

}  // namespace stria
