// The carve: a conservative volume that contains the object, from what the views of a turntable scan prove
// empty (docs/carving.md). Each decoded camera pixel with point X (depth Z) proves the camera ray empty up to
// Z - margin, and the projector ray to X empty up to X's projector depth - margin (the light reached X); a pixel
// decoded beyond the working box (the backdrop, the plate far away) proves its whole ray through the box empty;
// an undecoded pixel proves nothing. A voxel (a cube of the volume, in the turntable frame) is carved when ONE
// camera or projector view proves ALL of it empty: the cube's pixel footprint lies inside that device's image
// and its farthest corner is nearer than the least free depth over the footprint. The free-depth images are
// eroded by `dilate_px` pixels first, so a silhouette or a mixed pixel at an edge never carves its neighbour's
// surface. The volume is an octree (Szeliski 1993: test a cube against every view, subdivide where undecided);
// CarveDense evaluates the same test on every finest voxel, for the benchmark and as a cross-check.
// Optionally (CarveOptions::shadow_carving), projector-shadow pixels carve the carve voxels the projector would
// light with respect to the carve (shadow carving, docs/carving.md).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/calibration.h"
#include "geometry/mesh.h"
#include "geometry/rigid3.h"

namespace stria {

struct CarveOptions {
  Eigen::Vector3d box_min_mm = Eigen::Vector3d(-100, -100, -100);  // working box, turntable frame, mm
  Eigen::Vector3d box_max_mm = Eigen::Vector3d(100, 100, 100);     // (everything outside it counts as empty)
  double voxel_mm = 1.0;   // edge of the finest voxel, mm
  int max_depth = 12;      // octree levels at most: the box may span at most 2^max_depth voxels per axis
  double margin_mm = 1.0;  // free space ends this far before each decoded point (> 3 sigma of depth noise), mm
  int dilate_px = 1;       // free-depth images eroded by this many pixels (silhouettes, mixed pixels)
  bool use_projector = true;  // carve the projector ray to each decoded point too
  // Shadow carving (docs/carving.md, anchors-volumetric.md §5): a view's projector-shadow pixels
  // (CarveView::shadow) walk their camera ray front to back through the carve; a carve voxel that the projector
  // would light with respect to the current carve (its 8 corners inside the projector's image, and the segment
  // from it to the projector's centre free of the carve) cannot hold the first surface the ray meets, which is
  // dark, so it is empty; the walk stops at the first carve voxel in shadow. Then the carve is rebuilt, for
  // `shadow_passes` passes. Off by default: a false shadow (a dark albedo, a lit surface too dim for the
  // threshold) carves true surface.
  bool shadow_carving = false;
  int shadow_passes = 2;              // rebuild passes (carving only lights more voxels)
  double shadow_image_margin_px = 2;  // a voxel lit needs its corners this far inside the projector's image, px

  std::string Check() const;

};

// One view: its pose and its depth map.
struct CarveView {
  int view = 0;                   // the session's view index (for messages)
  Rigid3d camera_from_turntable;  // the view's pose
  cv::Mat depth;                  // CV_32FC1, camera Z in mm, NaN where no point (the camera's size)
  // Optional (empty: none): CV_8UC1 of the camera's size, non-zero where the pixel is proven to see the
  // background (EmptySceneBackground, carve/empty_scene.h): its ray is empty through the box, up to where it
  // comes within margin_mm of the box's floor (the plate), unless its own decoded point lies inside the box
  // (then the decode wins and the flag is ignored).
  cv::Mat background;
  // Optional (empty: none): CV_8UC1 of the camera's size, non-zero where the camera sees projector shadow
  // (ProjectorShadowMask, carve/projector_shadow.h); used when CarveOptions::shadow_carving is set.
  cv::Mat shadow;
};

enum class VoxelState : uint8_t {
  kUnknown = 0,  // not proven empty: may hold the object (the carve)
  kEmpty = 1,    // proven empty by some view, or outside the working box
};

// The finest-voxel grid of a working box: voxel (i, j, k) is the cube from box_min + voxel (i, j, k) to
// box_min + voxel (i + 1, j + 1, k + 1); cells = ceil(box extent / voxel) per axis.
struct VoxelGrid {
  Eigen::Vector3d origin_mm = Eigen::Vector3d::Zero();  // box_min
  double voxel_mm = 1;
  Eigen::Vector3i cells = Eigen::Vector3i::Zero();

  int64_t NumVoxels() const { return int64_t{cells.x()} * cells.y() * cells.z(); }
  int64_t Index(int i, int j, int k) const { return (int64_t{k} * cells.y() + j) * cells.x() + i; }
  Eigen::Vector3d Corner(int i, int j, int k) const { return origin_mm + voxel_mm * Eigen::Vector3d(i, j, k); }
  // The voxel holding `point` (turntable frame); false when the point is outside the grid.
  bool Locate(const Eigen::Vector3d& point, Eigen::Vector3i* voxel) const;
};

VoxelGrid MakeVoxelGrid(const CarveOptions& options);

struct CarveStats {
  int views = 0;
  int64_t decoded_pixels = 0;      // over all views
  int64_t background_pixels = 0;   // pixels whose whole ray carves from CarveView::background, over all views
  int64_t shadow_pixels = 0;       // projector-shadow pixels (CarveView::shadow) over all views
  int64_t shadow_carving_pixels = 0;  // of them, those whose ray shadow carving emptied further (last pass)
  double seconds_shadow = 0;       // the shadow walks, all passes
  int64_t nodes = 0;               // octree nodes (CarveOctree) or voxels (CarveDense)
  int64_t leaves = 0;              // octree leaves (CarveOctree)
  int64_t unknown_voxels = 0;      // finest voxels left in the carve
  double unknown_volume_mm3 = 0;   // their volume
  int64_t memory_bytes = 0;        // of the volume's storage
  double seconds_evidence = 0;     // building the free-depth images
  double seconds_carve = 0;        // the octree or the dense sweep
};

// The octree of a carve. Node 0 is the root, a cube of 2^depth finest voxels per side at the grid's origin;
// a node is a leaf (one state for all of its cube) or has 8 children, stored together (child c covers octant
// (c & 1, c >> 1 & 1, c >> 2 & 1)).
class CarveOctree {
 public:
  struct Node {
    uint32_t first_child = 0;  // 0: a leaf
    VoxelState state = VoxelState::kUnknown;
  };

  CarveOctree() = default;
  CarveOctree(VoxelGrid grid, int depth, std::vector<Node> nodes)
      : grid_(grid), depth_(depth), nodes_(std::move(nodes)) {}

  const VoxelGrid& grid() const { return grid_; }
  int depth() const { return depth_; }
  const std::vector<Node>& nodes() const { return nodes_; }
  // The state at a finest voxel; voxels outside the grid are kEmpty.
  VoxelState StateAt(int i, int j, int k) const;
  // The state at a point of the turntable frame (outside the working box: kEmpty).
  VoxelState StateAt(const Eigen::Vector3d& point) const;
  // Every finest voxel's state, indexed by VoxelGrid::Index.
  std::vector<VoxelState> ToDense() const;

 private:
  VoxelGrid grid_;
  int depth_ = 0;
  std::vector<Node> nodes_;
};

// Builds the carve of `views` with the octree. Throws InputError (naming the view) for a view whose depth map is
// not CV_32FC1 of the camera's size, or whose background or shadow mask is not CV_8UC1 of that size; a view
// without decoded (or background) pixels is skipped with a warning (it proves nothing); no views at all, or none
// with decoded pixels, is an InputError ("nothing to carve"). With CarveOptions::shadow_carving the views' shadow
// masks then carve in shadow_passes passes (CarveStats::shadow_*).
CarveOctree CarveWithOctree(const RigCalibration& rig, const std::vector<CarveView>& views,
                            const CarveOptions& options, CarveStats* stats = nullptr);

// The same carve, the same test on every finest voxel of a dense grid (states indexed by VoxelGrid::Index).
std::vector<VoxelState> CarveDense(const RigCalibration& rig, const std::vector<CarveView>& views,
                                   const CarveOptions& options, CarveStats* stats = nullptr);

// The boundary of the carve (the kUnknown voxels of `states`): every voxel face between an unknown voxel and an
// empty one or the grid's border, as two triangles, vertices shared, wound counter-clockwise seen from outside.
// Closed (every edge has an even number of faces); where two voxels touch only along an edge it is not a
// manifold. Empty when the carve is empty.
TriangleMesh CarveSurface(const VoxelGrid& grid, const std::vector<VoxelState>& states);

}  // namespace stria
