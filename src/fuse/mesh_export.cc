#include "fuse/mesh_export.h"

#include <algorithm>
#include <cstring>
#include <numeric>
#include <utility>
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
  // Sorted arrays instead of hash maps (the edges of a fused mesh are millions: the maps' allocations cost most of
  // the check, many times over under the sanitizers).
  MeshTopology topology;
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  topology.faces = static_cast<int64_t>(mesh.faces.size());
  auto degenerate = [](const Eigen::Vector3i& face) {
    return face(0) == face(1) || face(1) == face(2) || face(0) == face(2);
  };
  // One entry per face side: its undirected edge, its face and its direction (+1 for lo->hi, -1 for hi->lo).
  struct Side {
    uint64_t key;
    int face;
    int direction;
  };
  std::vector<Side> sides;
  sides.reserve(mesh.faces.size() * 3);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face(k) >= 0 && face(k) < num_vertices) << "face index " << face(k) << " of " << num_vertices;
    }
    if (degenerate(face)) {
      ++topology.degenerate_faces;
      continue;
    }
    for (int k = 0; k < 3; ++k) {
      const int a = face(k), b = face((k + 1) % 3);
      sides.push_back(Side{EdgeKey(a, b), static_cast<int>(f), a < b ? 1 : -1});
    }
  }
  std::sort(sides.begin(), sides.end(), [](const Side& x, const Side& y) {
    return x.key != y.key ? x.key < y.key : x.face < y.face;
  });
  // Faces sharing an edge are one component.
  std::vector<int> parent(mesh.faces.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (size_t begin = 0; begin < sides.size();) {
    size_t end = begin + 1;
    int direction = sides[begin].direction;
    while (end < sides.size() && sides[end].key == sides[begin].key) {
      direction += sides[end].direction;
      const int ra = Find(&parent, sides[begin].face), rb = Find(&parent, sides[end].face);
      if (ra != rb) parent[ra] = rb;
      ++end;
    }
    const size_t count = end - begin;
    ++topology.edges;
    if (count == 1) ++topology.boundary_edges;
    if (count > 2) ++topology.non_manifold_edges;
    if (count == 2 && direction != 0) ++topology.misoriented_edges;
    begin = end;
  }
  sides = {};
  std::vector<char> used(mesh.vertices.size(), 0);
  // The faces around each vertex (compressed rows, in face order).
  std::vector<int> first(mesh.vertices.size() + 1, 0);
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    if (degenerate(face)) continue;
    if (Find(&parent, static_cast<int>(f)) == static_cast<int>(f)) ++topology.components;
    for (int k = 0; k < 3; ++k) {
      used[face(k)] = 1;
      ++first[face(k) + 1];
    }
  }
  std::partial_sum(first.begin(), first.end(), first.begin());
  std::vector<int> around(static_cast<size_t>(first.back()));
  {
    std::vector<int> fill(first.begin(), first.end() - 1);
    for (size_t f = 0; f < mesh.faces.size(); ++f) {
      const Eigen::Vector3i& face = mesh.faces[f];
      if (degenerate(face)) continue;
      for (int k = 0; k < 3; ++k) around[fill[face(k)]++] = static_cast<int>(f);
    }
  }
  // Vertex fans: the faces around a vertex, linked through the edges they share at that vertex, must form one
  // group (a single fan); two cones touching at a vertex form two.
  std::vector<int> local;
  std::vector<std::pair<int, int>> by_other;  // (the face's other vertex, the face's place around v)
  for (int v = 0; v < num_vertices; ++v) {
    const int count = first[v + 1] - first[v];
    if (count < 2) continue;
    local.resize(count);
    std::iota(local.begin(), local.end(), 0);
    by_other.clear();
    for (int i = 0; i < count; ++i) {
      const Eigen::Vector3i& face = mesh.faces[around[first[v] + i]];
      for (int k = 0; k < 3; ++k) {
        if (face(k) != v) by_other.emplace_back(face(k), i);
      }
    }
    std::sort(by_other.begin(), by_other.end());
    for (size_t n = 1; n < by_other.size(); ++n) {
      if (by_other[n].first != by_other[n - 1].first) continue;
      const int ra = Find(&local, by_other[n - 1].second), rb = Find(&local, by_other[n].second);
      if (ra != rb) local[ra] = rb;
    }
    int groups = 0;
    for (int i = 0; i < count; ++i) groups += Find(&local, i) == i;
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
