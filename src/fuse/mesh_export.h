// Closed-mesh checks and the mesh formats fusion writes beside geometry's PLY (STL for printing, OBJ for
// everything else).
#pragma once

#include <cstdint>
#include <string>

#include "geometry/mesh.h"

namespace stria {

// What makes a mesh watertight and manifold, counted over undirected edges.
struct MeshTopology {
  int64_t faces = 0;
  int64_t edges = 0;
  int64_t boundary_edges = 0;      // in one face only (a hole)
  int64_t non_manifold_edges = 0;  // in three or more faces
  int64_t misoriented_edges = 0;   // in two faces that traverse it the same way (inconsistent orientation)
  int64_t degenerate_faces = 0;    // a repeated vertex index
  int64_t non_manifold_vertices = 0;  // the faces around the vertex form more than one fan
  int components = 0;              // connected through shared edges
  int64_t euler_characteristic = 0;  // V - E + F (2 per sphere-like component)
  // Every edge in exactly two faces traversed in opposite directions, no degenerate face, every vertex one fan.
  bool watertight_manifold() const {
    return faces > 0 && boundary_edges == 0 && non_manifold_edges == 0 && misoriented_edges == 0 &&
           degenerate_faces == 0 && non_manifold_vertices == 0;
  }
};

MeshTopology CheckMeshTopology(const TriangleMesh& mesh);

// Binary STL (float32, facet normals from the vertex order), atomically. Throws InputError when it cannot write.
void WriteMeshStl(const std::string& path, const TriangleMesh& mesh);
// ASCII OBJ (v and f lines, 1-based), atomically, with a comment line naming `frame`.
void WriteMeshObj(const std::string& path, const TriangleMesh& mesh, const std::string& frame);

}  // namespace stria
