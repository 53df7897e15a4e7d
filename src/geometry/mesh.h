// Triangle meshes: scene geometry for the simulated rig, ground truth for evaluation, and output.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "geometry/rigid3.h"

namespace stria {

struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;  // in mm
  std::vector<Eigen::Vector3i> faces;     // vertex indices, counter-clockwise seen from outside

  // The axis-aligned bounding box; both corners are zero for an empty mesh.
  void Bounds(Eigen::Vector3d* min_corner, Eigen::Vector3d* max_corner) const;
  // Applies b_from_a to every vertex (the mesh was in frame a).
  void Transform(const Rigid3d& b_from_a);
  void Scale(double factor);
  // Appends another mesh (its indices shifted).
  void Append(const TriangleMesh& other);
};

// Reads a mesh from PLY (ASCII or binary little/big endian, vertex x y z plus any other properties, faces as
// lists), OBJ (v and f lines; f with v, v/vt, v/vt/vn or v//vn; polygons fanned into triangles; negative indices)
// or STL (ASCII or binary; coincident vertices merged). The format is chosen by the file's extension.
// Throws InputError naming the file and the line or element that is malformed.
TriangleMesh ReadMesh(const std::string& path);

// Writes a binary little-endian PLY with vertex x y z (float) and faces, atomically.
void WriteMeshPly(const std::string& path, const TriangleMesh& mesh);

}  // namespace stria
