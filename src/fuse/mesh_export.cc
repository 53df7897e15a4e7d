#include "fuse/mesh_export.h"

#include <algorithm>
#include <cstring>
#include <numeric>
#include <unordered_map>
#include <vector>

#include "util/error.h"
#include "util/file_util.h"

namespace stria {
namespace {

uint64_t EdgeKey(int a, int b) {
  const uint32_t lo = static_cast<uint32_t>(std::min(a, b));
  const uint32_t hi = static_cast<uint32_t>(std::max(a, b));
  return (static_cast<uint64_t>(lo) << 32) | hi;
}

int Find(std::vector<int>* parent, int x) {
  while ((*parent)[x] != x) {
    (*parent)[x] = (*parent)[(*parent)[x]];
    x = (*parent)[x];
  }
  return x;
}

void AppendFloat32(double value, std::string* bytes) {
  const float f = static_cast<float>(value);
  char raw[4];
  std::memcpy(raw, &f, 4);
  bytes->append(raw, 4);
}

}  // namespace

MeshTopology CheckMeshTopology(const TriangleMesh& mesh) {
  MeshTopology topology;
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  topology.faces = static_cast<int64_t>(mesh.faces.size());
  // Per undirected edge: how many faces use it, and the sum of directions (+1 for lo->hi, -1 for hi->lo).
  struct EdgeUse {
    int count = 0;
    int direction = 0;
  };
  std::unordered_map<uint64_t, EdgeUse> edges;
  edges.reserve(mesh.faces.size() * 2);
  std::vector<int> parent(mesh.faces.size());
  std::iota(parent.begin(), parent.end(), 0);
  std::unordered_map<uint64_t, int> first_face_of_edge;
  first_face_of_edge.reserve(mesh.faces.size() * 2);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face(k) >= 0 && face(k) < num_vertices) << "face index " << face(k) << " of " << num_vertices;
    }
    if (face(0) == face(1) || face(1) == face(2) || face(0) == face(2)) {
      ++topology.degenerate_faces;
      continue;
    }
    for (int k = 0; k < 3; ++k) {
      const int a = face(k), b = face((k + 1) % 3);
      const uint64_t key = EdgeKey(a, b);
      EdgeUse& use = edges[key];
      ++use.count;
      use.direction += a < b ? 1 : -1;
      auto [it, inserted] = first_face_of_edge.emplace(key, static_cast<int>(f));
      if (!inserted) {
        const int ra = Find(&parent, it->second), rb = Find(&parent, static_cast<int>(f));
        if (ra != rb) parent[ra] = rb;
      }
    }
  }
  topology.edges = static_cast<int64_t>(edges.size());
  for (const auto& [key, use] : edges) {
    if (use.count == 1) ++topology.boundary_edges;
    if (use.count > 2) ++topology.non_manifold_edges;
    if (use.count == 2 && use.direction != 0) ++topology.misoriented_edges;
  }
  std::vector<char> used(mesh.vertices.size(), 0);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    if (face(0) == face(1) || face(1) == face(2) || face(0) == face(2)) continue;
    if (Find(&parent, static_cast<int>(f)) == static_cast<int>(f)) ++topology.components;
    for (int k = 0; k < 3; ++k) used[face(k)] = 1;
  }
  // Vertex fans: the faces around a vertex, linked through the edges they share at that vertex, must form one
  // group (a single fan); two cones touching at a vertex form two.
  std::vector<std::vector<int>> faces_of_vertex(mesh.vertices.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    if (face(0) == face(1) || face(1) == face(2) || face(0) == face(2)) continue;
    for (int k = 0; k < 3; ++k) faces_of_vertex[face(k)].push_back(static_cast<int>(f));
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    const std::vector<int>& around = faces_of_vertex[v];
    if (around.size() < 2) continue;
    // Union the faces around v that share a second vertex.
    std::vector<int> local(around.size());
    std::iota(local.begin(), local.end(), 0);
    std::unordered_map<int, int> by_other;
    for (size_t i = 0; i < around.size(); ++i) {
      const Eigen::Vector3i& face = mesh.faces[around[i]];
      for (int k = 0; k < 3; ++k) {
        if (face(k) == static_cast<int>(v)) continue;
        auto [it, inserted] = by_other.emplace(face(k), static_cast<int>(i));
        if (!inserted) {
          const int ra = Find(&local, it->second), rb = Find(&local, static_cast<int>(i));
          if (ra != rb) local[ra] = rb;
        }
      }
    }
    int groups = 0;
    for (size_t i = 0; i < local.size(); ++i) groups += Find(&local, static_cast<int>(i)) == static_cast<int>(i);
    if (groups > 1) ++topology.non_manifold_vertices;
  }
  const int64_t used_vertices = std::count(used.begin(), used.end(), 1);
  topology.euler_characteristic = used_vertices - topology.edges + (topology.faces - topology.degenerate_faces);
  return topology;
}

void WriteMeshStl(const std::string& path, const TriangleMesh& mesh) {
  std::string bytes(80, '\0');
  const std::string header = "stria mesh, units mm";
  std::copy(header.begin(), header.end(), bytes.begin());
  const uint32_t count = static_cast<uint32_t>(mesh.faces.size());
  char raw[4];
  std::memcpy(raw, &count, 4);
  bytes.append(raw, 4);
  bytes.reserve(bytes.size() + mesh.faces.size() * 50);
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face(k) >= 0 && face(k) < num_vertices) << "face index " << face(k) << " of " << num_vertices;
    }
    const Eigen::Vector3d& a = mesh.vertices[face(0)];
    const Eigen::Vector3d& b = mesh.vertices[face(1)];
    const Eigen::Vector3d& c = mesh.vertices[face(2)];
    Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() > 0) normal.normalize();
    for (int k = 0; k < 3; ++k) AppendFloat32(normal(k), &bytes);
    for (const Eigen::Vector3d* vertex : {&a, &b, &c}) {
      for (int k = 0; k < 3; ++k) AppendFloat32((*vertex)(k), &bytes);
    }
    bytes.append(2, '\0');  // attribute byte count
  }
  WriteFileAtomic(path, bytes);
}

void WriteMeshObj(const std::string& path, const TriangleMesh& mesh, const std::string& frame) {
  std::string text = "# written by stria; frame " + frame + ", units mm\n";
  text.reserve(text.size() + mesh.vertices.size() * 36 + mesh.faces.size() * 24);
  char line[128];
  for (const Eigen::Vector3d& vertex : mesh.vertices) {
    std::snprintf(line, sizeof(line), "v %.6g %.6g %.6g\n", vertex.x(), vertex.y(), vertex.z());
    text += line;
  }
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face(k) >= 0 && face(k) < num_vertices) << "face index " << face(k) << " of " << num_vertices;
    }
    std::snprintf(line, sizeof(line), "f %d %d %d\n", face(0) + 1, face(1) + 1, face(2) + 1);
    text += line;
  }
  WriteFileAtomic(path, text);
}

}  // namespace stria
