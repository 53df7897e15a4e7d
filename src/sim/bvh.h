// Ray casting against triangle meshes for the simulated rig (private to src/sim): a bounding volume hierarchy
// built with the binned surface-area heuristic and stored as a flat array of nodes, and the watertight
// ray-triangle test of Woop, Benthin and Wald (JCGT 2013), in double precision. "Watertight" means that a ray
// through an edge or a vertex shared by two triangles hits at least one of them: scans of meshes show no
// pin-holes.
#pragma once

#include <optional>
#include <vector>

#include <Eigen/Core>

#include "geometry/mesh.h"

namespace stria {

// A ray origin + t direction; the direction need not be unit length and t is measured in its units.
struct Ray {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();
};

struct TriangleHit {
  double t = 0;
  int triangle = -1;  // index into the mesh's faces
  double b1 = 0;      // barycentric weight of the face's second vertex
  double b2 = 0;      // barycentric weight of the face's third vertex
};

// The watertight intersection of a ray with one triangle, for t in (t_min, t_max). A ray in the triangle's
// plane, or a degenerate triangle, does not hit.
std::optional<TriangleHit> IntersectTriangle(const Ray& ray, const Eigen::Vector3d& v0, const Eigen::Vector3d& v1,
                                             const Eigen::Vector3d& v2, double t_min, double t_max);

class Bvh {
 public:
  Bvh() = default;
  // Builds the hierarchy over `mesh` (which it copies). Every face index must be valid (InternalError otherwise).
  explicit Bvh(const TriangleMesh& mesh);

  // The closest hit with t in (t_min, t_max), or nothing.
  std::optional<TriangleHit> Intersect(const Ray& ray, double t_min, double t_max) const;
  // True when any triangle is hit with t in (t_min, t_max) (stops at the first one found).
  bool Occluded(const Ray& ray, double t_min, double t_max) const;

  // Unit normal of a face from its winding (counter-clockwise seen from the side it points to); zero when the
  // face is degenerate.
  Eigen::Vector3d FaceNormal(int triangle) const;

  int num_triangles() const { return static_cast<int>(triangles_.size()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }
  int depth() const { return depth_; }

 private:
  struct Node {
    double box[2][3] = {{0, 0, 0}, {0, 0, 0}};  // lower and upper corner
    int first = 0;  // leaf: first entry of triangles_; interior: index of the second child (the first is next)
    int count = 0;  // leaf: number of triangles (> 0); interior: 0
  };
  struct Triangle {
    Eigen::Vector3d v0 = Eigen::Vector3d::Zero();
    Eigen::Vector3d v1 = Eigen::Vector3d::Zero();
    Eigen::Vector3d v2 = Eigen::Vector3d::Zero();
    int face = 0;  // index into the mesh's faces
  };
  struct BuildItem;

  int Build(std::vector<BuildItem>& items, int begin, int end, int depth);
  template <bool kAnyHit>
  std::optional<TriangleHit> Traverse(const Ray& ray, double t_min, double t_max) const;

  std::vector<Node> nodes_;
  std::vector<Triangle> triangles_;  // in leaf order
  std::vector<Eigen::Vector3d> face_normals_;
  int depth_ = 0;
};

}  // namespace stria
