// The scenes of the simulated rig (private to src/sim): exact analytic surfaces (convex planar faces and spheres)
// and triangle meshes, in the camera frame, in mm, with ray casting.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/mesh.h"
#include "geometry/rigid3.h"
#include "sim/bvh.h"
#include "sim/ground_truth.h"
#include "sim/sim_rig.h"

namespace stria {

struct SessionManifest;  // capture/session.h

inline constexpr double kPlateSizePerDistance = 2.0;  // plane and step plates: side 2 D
inline constexpr double kDefaultStepWidthMm = 40;
inline constexpr int kNumSteps = 4;

// A convex planar polygon. Its plane is normal . x = offset; the corners run counter-clockwise seen from the
// side the normal points to.
struct SceneFace {
  std::vector<Eigen::Vector3d> corners;
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
  double offset = 0;
  std::vector<Eigen::Vector3d> edge_normals;  // unit, in the plane, pointing inward
  std::vector<double> edge_offsets;           // inside: edge_normals[i] . x >= edge_offsets[i]
  // Circles about `centroid` in the face's plane that answer most hits without the edge tests: a point within
  // inner_radius_mm is inside every edge, one beyond outer_radius_mm (the farthest corner) is outside the face.
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double inner_radius_mm = 0;
  double outer_radius_mm = 0;
  int surface_id = 0;
  double albedo = 1;
  // When set, the albedo at a point of the face (camera frame, mm) instead of `albedo`: printed patterns drawn
  // exactly (the ChArUco board's squares and marker cells). Must be safe to call from several threads.
  std::function<double(const Eigen::Vector3d& point)> albedo_at;
};

struct SceneSphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 1;
  int surface_id = 0;
  double albedo = 1;
};

struct SceneHit {
  double t = 0;                                      // along the ray, in units of its direction
  Eigen::Vector3d point = Eigen::Vector3d::Zero();   // mm
  Eigen::Vector3d normal = Eigen::Vector3d::Zero();  // unit, facing the ray's origin
  int surface_id = 0;
  double albedo = 0;
};

// Convex face from corners (at least 3, coplanar, convex, counter-clockwise about the normal they imply).
SceneFace MakeFace(const std::vector<Eigen::Vector3d>& corners, int surface_id, double albedo);

class Scene {
 public:
  std::string name;
  std::vector<SceneFace> faces;
  std::vector<SceneSphere> spheres;
  TriangleMesh mesh;  // the triangle part of the scene (bunny or mesh), camera frame
  // The hierarchy over `mesh` in the frame mesh_bvh_from_scene maps the camera frame to (the object's frame before
  // the turntable turned it): rays are carried into that frame, so the views of a turntable scan share one
  // hierarchy (BuildScene keeps the last one built and reuses it for an equal mesh). Null without a mesh.
  std::shared_ptr<const Bvh> mesh_bvh;
  bool mesh_bvh_moved = false;   // false: mesh_bvh_from_scene is the identity and rays are used as they are
  Rigid3d mesh_bvh_from_scene;
  int mesh_surface_id = 0;
  double mesh_albedo = 1;
  int backdrop_surface_id = 0;  // the backdrop's surface id, 0 without a backdrop

  // The closest surface hit with t in (t_min, t_max).
  std::optional<SceneHit> Intersect(const Ray& ray, double t_min, double t_max) const;
  // True when any surface is hit with t in (t_min, t_max).
  bool Occluded(const Ray& ray, double t_min, double t_max) const;

  // The analytic surfaces: every face as a plane, every sphere.
  std::vector<ScenePrimitive> Primitives() const;
  // Everything as triangles (faces fanned, spheres tessellated with chord error below 0.01 mm), outward or
  // camera-facing winding.
  TriangleMesh Tessellate() const;
};

// Pattern 0 of `patterns`; throws InputError when the sequence's images are not the projector's size. The check
// every session writer of the simulator makes before rendering.
cv::Mat RenderFirstPattern(const PatternSequenceSpec& patterns, const LensModel& projector);

// The manifest every session writer of the simulator starts from: the rig's camera (the photometry's bit depth,
// `channels`) and projector, both with id "sim", `patterns`, and the ground-truth folder with its calibration file.
// The writer adds its notes and keys of its own.
SessionManifest SimSessionManifest(const SimRigOptions& options, const PatternSequenceSpec& patterns, int channels);

// The ChArUco variant of the "board" scene (options.board_marker_mm > 0; sim/charuco_scene.cc): one face, its
// squares and marker cells given by SceneFace::albedo_at.
void AddCharucoBoard(const SimSceneOptions& options, Scene* scene);

// Builds the scene `options` names (options must be valid). Throws InputError for a missing or bad mesh file.
Scene BuildScene(const SimSceneOptions& options);

}  // namespace stria
