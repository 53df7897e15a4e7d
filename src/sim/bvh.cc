#include "sim/bvh.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "util/error.h"

namespace stria {
namespace {

constexpr int kNumBins = 16;
constexpr int kMaxLeafSize = 8;      // a node this small becomes a leaf when splitting does not pay
constexpr int kMinSplitSize = 3;     // smaller nodes are always leaves
constexpr int kMaxDepth = 60;        // below the traversal stack's size
constexpr int kStackSize = 64;
constexpr double kTraversalCost = 1.0;  // relative to one triangle test
// Widens a box's exit distance so rounding in the slab test never culls a box the ray touches (Ize 2013).
constexpr double kSlabSafety = 1.0 + 1e-12;
constexpr double kTinyDirection = 1e-300;

// A ray set up for the watertight test: the axis of largest direction component becomes z, and the shear
// that maps the direction onto z.
struct PreparedRay {
  Eigen::Vector3d origin;
  double origin_array[3] = {0, 0, 0};
  double inverse_direction[3] = {0, 0, 0};
  int near_corner[3] = {0, 0, 0};  // per axis, 0 (lower) or 1 (upper): the slab the ray enters first
  int kx = 0, ky = 1, kz = 2;
  double sx = 0, sy = 0, sz = 1;
};

PreparedRay Prepare(const Ray& ray) {
  PreparedRay prepared;
  prepared.origin = ray.origin;
  const Eigen::Vector3d& d = ray.direction;
  for (int i = 0; i < 3; ++i) {
    const double component = std::abs(d[i]) < kTinyDirection ? std::copysign(kTinyDirection, d[i]) : d[i];
    prepared.inverse_direction[i] = 1.0 / component;
    prepared.near_corner[i] = component < 0 ? 1 : 0;
    prepared.origin_array[i] = ray.origin[i];
  }
  d.cwiseAbs().maxCoeff(&prepared.kz);
  prepared.kx = (prepared.kz + 1) % 3;
  prepared.ky = (prepared.kx + 1) % 3;
  if (d[prepared.kz] < 0) std::swap(prepared.kx, prepared.ky);  // keeps the winding
  prepared.sx = d[prepared.kx] / d[prepared.kz];
  prepared.sy = d[prepared.ky] / d[prepared.kz];
  prepared.sz = 1.0 / d[prepared.kz];
  return prepared;
}

std::optional<TriangleHit> Watertight(const PreparedRay& ray, const Eigen::Vector3d& v0, const Eigen::Vector3d& v1,
                                      const Eigen::Vector3d& v2, double t_min, double t_max) {
  const Eigen::Vector3d a = v0 - ray.origin;
  const Eigen::Vector3d b = v1 - ray.origin;
  const Eigen::Vector3d c = v2 - ray.origin;
  const double ax = a[ray.kx] - ray.sx * a[ray.kz];
  const double ay = a[ray.ky] - ray.sy * a[ray.kz];
  const double bx = b[ray.kx] - ray.sx * b[ray.kz];
  const double by = b[ray.ky] - ray.sy * b[ray.kz];
  const double cx = c[ray.kx] - ray.sx * c[ray.kz];
  const double cy = c[ray.ky] - ray.sy * c[ray.kz];
  // Edge functions; the one of a shared edge is computed from the same two sheared vertices in either triangle,
  // so it is exactly the negative of its neighbour's and no ray slips between them.
  const double u = cx * by - cy * bx;
  const double v = ax * cy - ay * cx;
  const double w = bx * ay - by * ax;
  if ((u < 0 || v < 0 || w < 0) && (u > 0 || v > 0 || w > 0)) return std::nullopt;
  const double det = u + v + w;
  if (det == 0) return std::nullopt;
  const double t_scaled = u * (ray.sz * a[ray.kz]) + v * (ray.sz * b[ray.kz]) + w * (ray.sz * c[ray.kz]);
  const double inverse_det = 1.0 / det;
  const double t = t_scaled * inverse_det;
  if (!(t > t_min && t < t_max)) return std::nullopt;
  TriangleHit hit;
  hit.t = t;
  hit.b1 = v * inverse_det;
  hit.b2 = w * inverse_det;
  return hit;
}

// Entry distance of the ray into the box within (t_min, t_max), or infinity when it misses.
double BoxEntry(const PreparedRay& ray, const double (&box)[2][3], double t_min, double t_max) {
  double t_near = t_min;
  double t_far = t_max;
  for (int i = 0; i < 3; ++i) {
    const double t0 = (box[ray.near_corner[i]][i] - ray.origin_array[i]) * ray.inverse_direction[i];
    const double t1 = (box[1 - ray.near_corner[i]][i] - ray.origin_array[i]) * ray.inverse_direction[i];
    t_near = t0 > t_near ? t0 : t_near;
    t_far = t1 * kSlabSafety < t_far ? t1 * kSlabSafety : t_far;
  }
  return t_near <= t_far ? t_near : std::numeric_limits<double>::infinity();
}

// Scalar code in the build's inner loops: the same values as Eigen's cwiseMin/cwiseMax, which the sanitizer
// builds do not inline (Bin::Grow and HalfArea were 1.8 % of pipeline/fuse_scan_test's CPU time there, self).
double HalfArea(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper) {
  const double ex = std::max(upper[0] - lower[0], 0.0), ey = std::max(upper[1] - lower[1], 0.0),
               ez = std::max(upper[2] - lower[2], 0.0);
  return ex * ey + ey * ez + ez * ex;
}

int BinIndex(double coordinate, double lower, double scale) {
  return std::min(kNumBins - 1, static_cast<int>((coordinate - lower) * scale));
}

struct Bin {
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d upper = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());
  int count = 0;
  void Grow(const Eigen::Vector3d& box_lower, const Eigen::Vector3d& box_upper) {
    for (int i = 0; i < 3; ++i) {
      lower[i] = std::min(lower[i], box_lower[i]);
      upper[i] = std::max(upper[i], box_upper[i]);
    }
  }
};

}  // namespace

struct Bvh::BuildItem {
  Eigen::Vector3d lower, upper, centroid;
  int triangle = 0;
};

std::optional<TriangleHit> IntersectTriangle(const Ray& ray, const Eigen::Vector3d& v0, const Eigen::Vector3d& v1,
                                             const Eigen::Vector3d& v2, double t_min, double t_max) {
  return Watertight(Prepare(ray), v0, v1, v2, t_min, t_max);
}

Bvh::Bvh(const TriangleMesh& mesh) {
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  std::vector<BuildItem> items;
  items.reserve(mesh.faces.size());
  face_normals_.reserve(mesh.faces.size());
  for (size_t f = 0; f < mesh.faces.size(); ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face[k] >= 0 && face[k] < num_vertices) << "face " << f << " has vertex index " << face[k];
    }
    const Eigen::Vector3d& a = mesh.vertices[face[0]];
    const Eigen::Vector3d& b = mesh.vertices[face[1]];
    const Eigen::Vector3d& c = mesh.vertices[face[2]];
    BuildItem item;
    item.lower = a.cwiseMin(b).cwiseMin(c);
    item.upper = a.cwiseMax(b).cwiseMax(c);
    item.centroid = (a + b + c) / 3.0;
    item.triangle = static_cast<int>(f);
    items.push_back(item);
    const Eigen::Vector3d normal = (b - a).cross(c - a);
    const double norm = normal.norm();
    face_normals_.push_back(norm > 0 ? Eigen::Vector3d(normal / norm) : Eigen::Vector3d::Zero());
  }
  if (items.empty()) return;
  nodes_.reserve(2 * items.size());
  triangles_.reserve(items.size());
  Build(items, 0, static_cast<int>(items.size()), 1);
  for (Triangle& triangle : triangles_) {
    const Eigen::Vector3i& face = mesh.faces[triangle.face];
    triangle.v0 = mesh.vertices[face[0]];
    triangle.v1 = mesh.vertices[face[1]];
    triangle.v2 = mesh.vertices[face[2]];
  }
}

int Bvh::Build(std::vector<BuildItem>& items, int begin, int end, int depth) {
  depth_ = std::max(depth_, depth);
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  Bin bounds, centroids;
  for (int i = begin; i < end; ++i) {
    bounds.Grow(items[i].lower, items[i].upper);
    centroids.Grow(items[i].centroid, items[i].centroid);
  }
  for (int i = 0; i < 3; ++i) {
    nodes_[index].box[0][i] = bounds.lower[i];
    nodes_[index].box[1][i] = bounds.upper[i];
  }
  const int count = end - begin;

  // The cheapest binned split over the three axes, in units of triangle tests.
  double best_cost = std::numeric_limits<double>::infinity();
  int best_axis = -1;
  int best_bin = 0;
  const Eigen::Vector3d extent = centroids.upper - centroids.lower;
  if (count >= kMinSplitSize && depth < kMaxDepth) {
    const double parent_area = HalfArea(bounds.lower, bounds.upper);
    for (int axis = 0; axis < 3; ++axis) {
      if (!(extent[axis] > 0)) continue;
      const double scale = kNumBins / extent[axis];
      std::array<Bin, kNumBins> bins;
      for (int i = begin; i < end; ++i) {
        const int b = BinIndex(items[i].centroid[axis], centroids.lower[axis], scale);
        bins[b].Grow(items[i].lower, items[i].upper);
        ++bins[b].count;
      }
      std::array<double, kNumBins> right_cost{};
      Bin right;
      for (int b = kNumBins - 1; b > 0; --b) {
        right.Grow(bins[b].lower, bins[b].upper);
        right.count += bins[b].count;
        right_cost[b] = right.count > 0 ? HalfArea(right.lower, right.upper) * right.count : 0.0;
      }
      Bin left;
      for (int b = 0; b < kNumBins - 1; ++b) {
        left.Grow(bins[b].lower, bins[b].upper);
        left.count += bins[b].count;
        if (left.count == 0 || left.count == count) continue;
        const double cost =
            kTraversalCost + (HalfArea(left.lower, left.upper) * left.count + right_cost[b + 1]) / parent_area;
        if (cost < best_cost) {
          best_cost = cost;
          best_axis = axis;
          best_bin = b;
        }
      }
    }
  }
  const bool split = best_axis >= 0 && (best_cost < count || count > kMaxLeafSize);
  if (!split) {
    nodes_[index].first = static_cast<int>(triangles_.size());
    nodes_[index].count = count;
    for (int i = begin; i < end; ++i) {
      Triangle triangle;
      triangle.face = items[i].triangle;
      triangles_.push_back(triangle);
    }
    return index;
  }
  const double scale = kNumBins / extent[best_axis];
  const double lower = centroids.lower[best_axis];
  const auto middle = std::partition(items.begin() + begin, items.begin() + end, [&](const BuildItem& item) {
    return BinIndex(item.centroid[best_axis], lower, scale) <= best_bin;
  });
  const int mid = static_cast<int>(middle - items.begin());
  Build(items, begin, mid, depth + 1);
  const int second = Build(items, mid, end, depth + 1);
  nodes_[index].first = second;
  nodes_[index].count = 0;
  return index;
}

template <bool kAnyHit>
std::optional<TriangleHit> Bvh::Traverse(const Ray& ray, double t_min, double t_max) const {
  if (nodes_.empty()) return std::nullopt;
  const PreparedRay prepared = Prepare(ray);
  std::optional<TriangleHit> best;
  double closest = t_max;
  if (!std::isfinite(BoxEntry(prepared, nodes_[0].box, t_min, closest))) return best;
  struct Pending {
    int node;
    double t_entry;
  };
  std::array<Pending, kStackSize> stack;
  int stack_size = 0;
  int current = 0;
  while (true) {
    const Node& node = nodes_[current];
    if (node.count > 0) {
      for (int i = node.first; i < node.first + node.count; ++i) {
        const Triangle& triangle = triangles_[i];
        std::optional<TriangleHit> hit = Watertight(prepared, triangle.v0, triangle.v1, triangle.v2, t_min, closest);
        if (!hit) continue;
        hit->triangle = triangle.face;
        if (kAnyHit) return hit;
        closest = hit->t;
        best = hit;
      }
    } else {
      int first = current + 1;
      int second = node.first;
      double t_first = BoxEntry(prepared, nodes_[first].box, t_min, closest);
      double t_second = BoxEntry(prepared, nodes_[second].box, t_min, closest);
      if (t_second < t_first) {
        std::swap(t_first, t_second);
        std::swap(first, second);
      }
      if (std::isfinite(t_first)) {
        if (std::isfinite(t_second)) stack[stack_size++] = {second, t_second};
        current = first;
        continue;
      }
    }
    // The next pending node that can still hold a closer hit.
    while (true) {
      if (stack_size == 0) return best;
      const Pending& pending = stack[--stack_size];
      if (pending.t_entry <= closest) {
        current = pending.node;
        break;
      }
    }
  }
}

std::optional<TriangleHit> Bvh::Intersect(const Ray& ray, double t_min, double t_max) const {
  return Traverse<false>(ray, t_min, t_max);
}

bool Bvh::Occluded(const Ray& ray, double t_min, double t_max) const {
  return Traverse<true>(ray, t_min, t_max).has_value();
}

Eigen::Vector3d Bvh::FaceNormal(int triangle) const {
  STRIA_CHECK(triangle >= 0 && triangle < static_cast<int>(face_normals_.size()));
  return face_normals_[triangle];
}

}  // namespace stria
