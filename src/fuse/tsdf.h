// A truncated signed distance volume over a box in the turntable frame, fused from organised depth maps, and its
// extraction into a closed surface with Curless & Levoy's hole filling.
//
// Each voxel (centre x) is projected into every view with the camera lens (distortion included) and reads the
// depth d of the nearest pixel. The signed distance along the ray is sdf = (d - z) |ray| / z, z the voxel's depth.
//  - |sdf| <= truncation: a weighted running mean of s / truncation, with s = n . (x - p) the distance of the
//    voxel to the tangent plane of the pixel's point p (normal n, facing the camera), clamped to the
//    truncation, and weight = the pixel's weight (confidence x cos of the view angle, from FilterView). The
//    point-to-plane distance does not depend on where in the pixel the voxel projects (the projective sdf of the
//    nearest pixel is off by up to half a pixel's footprint times the tangent of the slant);
//  - sdf > truncation: the voxel lies in front of the surface the pixel saw, so it is known empty;
//  - sdf < -truncation, or the pixel has no depth: the view says nothing (KinectFusion's rule).
// A pixel with a depth but no weight (an eroded depth edge, whose depth FilterView set to the least depth around
// it, or a point outside the working box) is free-space evidence only: the voxels in front of its depth by more
// than free_space_margin_mm are known empty (not only those beyond the truncation: the band in front of such a
// depth would otherwise stay unseen, and the hole filling would make it solid, a lip of the truncation's
// height standing out of the surface along every edge of a measured patch).
// A voxel with no TSDF weight is "empty" when a view saw through it and "unseen" otherwise. Extraction runs on
// the field F = TSDF where observed, +1 where empty and, with fill_holes, -1 (solid) where unseen and inside the
// carve (a callback; without one, every unseen voxel counts as inside the carve), +1 where unseen outside it.
// The zero level of F closes the observed surface along the boundary between empty and unseen space, so the
// mesh is watertight. The box is padded with empty voxels, so the surface never touches the border. Beside the
// measured band, the fill's values are then diffused from the measured ones (TsdfOptions::diffusion_iterations),
// and the solid is made a ball (genus_zero).
//
// Surface extraction is marching tetrahedra (the Kuhn split of every cube into six tetrahedra around its main
// diagonal, identical in all cubes, so neighbouring cubes share their face diagonals): vertices lie on tetrahedron
// edges and are shared between the cells that meet there, so the mesh is a closed 2-manifold whenever no sample
// of F is exactly zero (zeros are nudged to +1e-6). Triangles are oriented with their normals toward +F (out of
// the object).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/lens_model.h"
#include "geometry/mesh.h"
#include "geometry/rigid3.h"

namespace stria {

struct TsdfOptions {
  double voxel_mm = 0.5;
  double truncation_mm = 0;  // 0 = 4 voxels; must cover the depth noise (about 3 sigma)
  // A zero-weight pixel's depth (see above) proves its line of sight empty up to this distance (mm, along the
  // ray) in front of it; FilterView's edge depths are already the least depth of their window. < 0 = the
  // truncation (the band in front of such pixels stays unseen, the behaviour before).
  double free_space_margin_mm = 0;
  bool fill_holes = true;    // close the surface where empty meets unseen (else unseen counts as empty)
  // The hole filling's solid (unseen voxels inside the carve, and the observed inside) is closed
  // morphologically by this many voxels (a cube of side 2 r + 1): seen-through voxels WITHOUT TSDF weight in
  // gaps narrower than about 2 r voxels inside it become solid. A single seen-through pixel ray leaves a tube of
  // empty voxels through unseen space; each such tube is a tunnel (a handle) of the surface. 0 = off.
  // With 2 (a 5x5x5 cube) and the measured band closed by 1 (below), the decoded bunny is genus 0 on the full rig
  // (Euler 0 with 1) and at 0.4 scale with both (docs/fusion.md "Decoded views"). The default is 0 since the
  // genus-0 pass (genus_zero) came: it caps what the closing closed at less cost to the fill's accuracy (decoded
  // bunny, full rig: observed accuracy 0.091 mm without the closing, 0.106 mm with 2).
  int fill_closing_voxels = 0;
  // The measured band is closed too, by this many voxels (computed from the same solid): a voxel WITH TSDF
  // weight outside the solid but inside this closing is set just inside (-1e-3), so the surface moves there by
  // less than a voxel. Decoded views leave gaps in the solid a voxel or two wide along the measured surface (each
  // a tunnel, a handle of the mesh): at 0.4 scale Euler -10 without this, 2 (genus 0) with it (docs/fusion.md
  // "Decoded views"). Only with fill_closing_voxels > 0. 0 = off.
  int fill_closing_observed_voxels = 1;
  // Turntable scans: the band of this height at the bottom of the box (z from box_min.z, the box standing on
  // the plate) is where a camera looking along the plate cannot see: its rays there end on the plate, which at
  // such grazing angles rarely decodes, so the band is unseen around the object, not only under it, and the hole
  // filling would lay a slab over the whole plate. Within the band an unseen voxel is solid only where the
  // voxel of its column at the band's top is solid: the object's cross-section there continues straight down to
  // the plate it stands on. 0 = off (no plate at the box's bottom).
  double support_band_mm = 0;
  // Volumetric diffusion of the hole filling (Davis, Marschner, Garr, Levoy 2002, "Filling holes in complex
  // surfaces using volumetric diffusion"), after the closing: within diffusion_band_voxels of a measured voxel,
  // the voxels without TSDF weight take the mean of their six neighbours, over diffusion_iterations sweeps of
  // red-black successive over-relaxation (factor diffusion_relaxation; fewer when no voxel changes by more than
  // 1e-5 in a sweep), so the fill continues the measured band's signed distance instead of lying on the
  // boundary of the seen-through space. Measured voxels are fixed; voxels at F > 0 (seen through, outside the
  // carve, or left empty by the support band) stay positive and the closing's solid stays negative, so only
  // unseen voxels inside the carve can change sign (the mesh stays inside the carve). 0 iterations = off (the
  // fill is the -1 / +1 boundary). On the decoded bunny the sweeps converge in about 55 (1-3 s at 0.4 scale),
  // and a band of 8 voxels measured best of 4, 6, 8, 10 and 16 (docs/fusion.md "Volumetric diffusion of the
  // fill").
  int diffusion_iterations = 100;
  int diffusion_band_voxels = 8;
  // The diffusion keeps the fill's topology (its genus): an unseen voxel it takes outside moves there only when
  // the move is simple (IsSimpleSample below), the farthest outside first; the others stay just inside.
  bool diffusion_keeps_topology = true;
  double diffusion_relaxation = 1.8;  // in (0, 2); 1 = Gauss-Seidel
  // The surface is made a sphere (genus 0, one component), after the closing and the diffusion: only the largest
  // connected part of the solid is kept, and the outside is grown from the box's border through voxels at F >= 0,
  // the greatest F first, one simple voxel at a time (IsSimpleSample), so it cannot open a tunnel; what it cannot
  // take (a cap across each handle, the cavities) is set just inside (-1e-3), a change of less than a voxel.
  // For objects of genus 0 (the bunny). false = keep whatever topology the fill gives.
  bool genus_zero = true;
  // Components of the mesh with fewer faces than this fraction of the largest are dropped (floaters).
  double min_component_fraction = 0.02;
  int threads = 0;  // 0 = all cores
  std::string Check() const;
};

// One view's input to the volume.
struct TsdfView {
  cv::Mat depth;   // CV_32FC1, Z in the camera frame (mm), NaN where none (FilteredView::depth)
  cv::Mat weight;  // CV_32FC1, same size, >= 0 (FilteredView::weight)
  cv::Mat points;   // CV_32FC3, same size, camera frame (mm), read where weight > 0
  cv::Mat normals;  // CV_32FC3, same size, unit, facing the camera, read where weight > 0 (FilteredView::normals)
  Rigid3d camera_from_turntable;
};

// True for points (turntable frame, mm) inside the carve; an empty function means "no carve". Called from
// several threads at once: it must be thread-safe.
using CarveContains = std::function<bool(const Eigen::Vector3d& point_in_turntable)>;

struct TsdfStats {
  int64_t voxels = 0;
  int64_t observed = 0;  // with TSDF weight
  int64_t empty = 0;     // seen through, without weight
  int64_t unseen = 0;
  int64_t filled = 0;    // unseen voxels made solid by the hole filling
  int64_t closed = 0;    // seen-through voxels made solid by the closing (fill_closing_voxels)
  int64_t closed_observed = 0;  // voxels with TSDF weight set just inside (fill_closing_observed_voxels)
  int64_t unsupported = 0;  // unseen voxels of the support band left empty (support_band_mm)
  int64_t diffused = 0;           // voxels the diffusion updated (diffusion_iterations)
  int64_t diffused_to_empty = 0;  // of them, unseen voxels inside the carve that ended outside (F > 0)
  int64_t diffusion_kept_inside = 0;  // of those, voxels kept inside for the topology (diffusion_keeps_topology)
  double diffusion_last_change = 0;  // the largest change of F in the last sweep
  int diffusion_sweeps = 0;          // sweeps run (they end early when no voxel changes by 1e-5)
  int64_t genus_zero_dropped = 0;      // solid voxels of parts other than the largest, set outside (genus_zero)
  int64_t genus_zero_kept_inside = 0;  // voxels at F >= 0 set just inside: the caps of handles and the cavities
  int components_kept = 0;
  int components_dropped = 0;
  double integrate_seconds = 0;
  double extract_seconds = 0;  // includes diffusion_seconds
  double diffusion_seconds = 0;
  double genus_zero_seconds = 0;  // included in extract_seconds too
  double memory_mb = 0;  // of the volume's arrays
};

// Fuses the views into a volume over [box_min, box_max] (turntable frame) and extracts the closed surface.
// `vertex_observed`, when given, gets one flag per vertex: 1 on the measured surface (between two voxels with TSDF
// weight), 0 on the hole filling.
// Throws InputError when the options are invalid, the box is empty, or the grid would exceed 2^31 voxels; sizes
// of the maps differing from the camera's are a caller bug.
TriangleMesh FuseTsdf(const std::vector<TsdfView>& views, const LensModel& camera, const Eigen::Vector3d& box_min,
                      const Eigen::Vector3d& box_max, const TsdfOptions& options, const CarveContains& carve = {},
                      TsdfStats* stats = nullptr, std::vector<uint8_t>* vertex_observed = nullptr);

// Marching tetrahedra on a scalar grid: `values` has nx*ny*nz samples, x fastest, sample (i, j, k) at
// origin + voxel_mm * (i, j, k). Returns the zero level with normals toward positive values. The grid's border
// samples should be positive for a closed surface.
// With `measured` (one flag per sample) and `vertex_measured`, each vertex is flagged 1 when both samples of its
// edge are measured (a vertex of the observed surface, not of the hole filling).
TriangleMesh ExtractZeroLevel(const std::vector<float>& values, int nx, int ny, int nz,
                              const Eigen::Vector3d& origin, double voxel_mm,
                              const std::vector<uint8_t>* measured = nullptr,
                              std::vector<uint8_t>* vertex_measured = nullptr);

// True when a grid sample of ExtractZeroLevel's triangulation can change sides (inside: value < 0) without changing
// the topology of the inside or of the outside (a simple point): bit n of `inside_neighbours` (< 2^14) says
// whether its neighbour at offset n is inside, the offsets being (1,0,0), (0,1,0), (1,1,0), (0,0,1), (1,0,1),
// (0,1,1), (1,1,1) and then their negatives in the same order (the triangulation's 14 neighbours of a sample).
bool IsSimpleSample(uint32_t inside_neighbours);

// Keeps the connected components (faces sharing vertices) with at least `min_fraction` of the largest one's
// faces; returns how many were dropped. Unused vertices are removed (and their entries of `vertex_flags`, when
// given, one per vertex).
int DropSmallComponents(TriangleMesh* mesh, double min_fraction, int* kept = nullptr,
                        std::vector<uint8_t>* vertex_flags = nullptr);

}  // namespace stria
