#include "fuse/tsdf.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>
#include <queue>
#include <unordered_map>
#include <utility>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

int NumThreads(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Voxel states besides the TSDF weight.
constexpr uint8_t kSeenEmpty = 1;

// The largest normalised radius² the camera's image reaches (its corners), with a margin: voxels projecting
// beyond it are outside the view, whatever the distortion polynomial does out there.
double MaxNormalisedRadius2(const LensModel& camera) {
  double max_r2 = 0;
  for (const Eigen::Vector2d& corner : {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(camera.width - 0.5, -0.5),
                                       Eigen::Vector2d(-0.5, camera.height - 0.5),
                                       Eigen::Vector2d(camera.width - 0.5, camera.height - 0.5)}) {
    Eigen::Vector3d ray;
    if (camera.Unproject(corner, &ray)) max_r2 = std::max(max_r2, ray.head<2>().squaredNorm());
  }
  STRIA_CHECK(max_r2 > 0) << "the camera's image corners do not unproject";
  return max_r2 * 1.2 * 1.2;
}

// Kuhn's split of the unit cube into six tetrahedra around the diagonal (0,0,0)-(1,1,1): for each order (a, b, c)
// of the axes, the path 0 -> e_a -> e_a + e_b -> (1,1,1). Corners are numbered x + 2 y + 4 z.
constexpr std::array<std::array<int, 4>, 6> kTetrahedra = {{
    {0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7}, {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7},
}};

// Max (dilate = true) or min filter of a 0/1 mask over a cube of side 2 r + 1, separably along x, y and z.
// Samples beyond the grid count as 0 for the max and are ignored for the min.
void BoxFilter(std::vector<uint8_t>* mask, int nx, int ny, int nz, int r, bool dilate, int threads) {
  const int64_t strides[3] = {1, nx, static_cast<int64_t>(nx) * ny};
  const int sizes[3] = {nx, ny, nz};
  std::vector<uint8_t> out(mask->size());
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
#pragma omp parallel for num_threads(threads) schedule(static)
    for (int q = 0; q < sizes[a2]; ++q) {
      for (int p = 0; p < sizes[a1]; ++p) {
        const int64_t row = p * strides[a1] + q * strides[a2];
        for (int t = 0; t < sizes[axis]; ++t) {
          uint8_t value = dilate ? 0 : 1;
          for (int d = std::max(0, t - r); d <= std::min(sizes[axis] - 1, t + r); ++d) {
            const uint8_t m = (*mask)[row + d * strides[axis]];
            value = dilate ? std::max(value, m) : std::min(value, m);
          }
          out[row + t * strides[axis]] = value;
        }
      }
    }
    mask->swap(out);
  }
}

// The 14 neighbours of a grid sample in the Kuhn triangulation (the tetrahedra of ExtractZeroLevel): the offsets
// in {0,1}^3 other than 0 and their negatives. Bit n of a neighbourhood mask is kNeighbours[n].
constexpr std::array<std::array<int, 3>, 14> kNeighbours = {{
    {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}, {1, 1, 1},
    {-1, 0, 0}, {0, -1, 0}, {-1, -1, 0}, {0, 0, -1}, {-1, 0, -1}, {0, -1, -1}, {-1, -1, -1},
}};

bool IsNeighbourOffset(int dx, int dy, int dz) {
  for (const std::array<int, 3>& d : kNeighbours) {
    if (d[0] == dx && d[1] == dy && d[2] == dz) return true;
  }
  return false;
}

// Number of connected parts of the neighbours in `mask`, two neighbours being connected when they share an edge
// of the triangulation (their difference is itself a neighbour offset).
int LinkComponents(uint32_t mask) {
  int parts = 0;
  uint32_t left = mask;
  while (left) {
    ++parts;
    uint32_t frontier = left & (~left + 1);  // the lowest bit
    left &= ~frontier;
    while (frontier) {
      const int a = __builtin_ctz(frontier);
      frontier &= frontier - 1;
      for (int b = 0; b < 14; ++b) {
        if (!(left & (1u << b))) continue;
        if (IsNeighbourOffset(kNeighbours[b][0] - kNeighbours[a][0], kNeighbours[b][1] - kNeighbours[a][1],
                              kNeighbours[b][2] - kNeighbours[a][2])) {
          left &= ~(1u << b);
          frontier |= 1u << b;
        }
      }
    }
  }
  return parts;
}

}  // namespace

bool IsSimpleSample(uint32_t inside_neighbours) {
  // The link of a sample (its 14 neighbours with the triangulation's edges between them) is a triangulated
  // sphere; the triangulation is a flag complex, so the part of the link inside is the subcomplex induced by the
  // inside neighbours. Changing the sample's side keeps the homotopy type of the inside and of the outside iff
  // that part is contractible, i.e. (on a sphere, by Alexander duality) it and the rest are both non-empty and
  // connected.
  static const std::vector<uint8_t> table = [] {
    std::vector<uint8_t> simple(1u << 14);
    for (uint32_t mask = 0; mask < (1u << 14); ++mask) {
      simple[mask] = LinkComponents(mask) == 1 && LinkComponents(~mask & ((1u << 14) - 1)) == 1;
    }
    return simple;
  }();
  STRIA_CHECK(inside_neighbours < (1u << 14)) << inside_neighbours;
  return table[inside_neighbours] != 0;
}

namespace {

// Volumetric diffusion of the hole filling (Davis, Marschner, Garr, Levoy 2002): within
// options.diffusion_band_voxels of a measured voxel, every voxel without TSDF weight takes the mean of its six
// neighbours (red-black successive over-relaxation, options.diffusion_iterations sweeps), so the field continues
// the measured band's signed distance into the unseen space beside it. Measured voxels and voxels beyond the band
// keep their values. Bounds keep the evidence: a voxel at F > 0 (seen through, outside the carve, or left empty by
// the support band) stays >= kDiffusionBound (outside), a seen-through voxel that the closing made solid stays
// <= -kDiffusionBound; only unseen voxels inside the carve (F = -1) may change sign.
constexpr float kDiffusionBound = 1e-3f;
// The sweeps end early once none changes F by more than this (in units of the truncation).
constexpr float kDiffusionTolerance = 1e-5f;

void DiffuseFill(const std::vector<float>& weight, const std::vector<uint8_t>& state, int nx, int ny, int nz,
                 const TsdfOptions& options, int threads, std::vector<float>* field, TsdfStats* stats) {
  const int px = nx + 2, py = ny + 2, pz = nz + 2;
  auto padded_of = [&](int i, int j, int k) {
    return (i + 1) + static_cast<int64_t>(px) * ((j + 1) + static_cast<int64_t>(py) * (k + 1));
  };
  std::vector<uint8_t> near(field->size(), 0);
#pragma omp parallel for num_threads(threads) schedule(static)
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        near[padded_of(i, j, k)] = weight[i + static_cast<int64_t>(nx) * (j + static_cast<int64_t>(ny) * k)] > 0;
      }
    }
  }
  BoxFilter(&near, px, py, pz, options.diffusion_band_voxels, true, threads);
  // The free voxels by colour ((i + j + k) even or odd: each colour's neighbours are all of the other one), and
  // each one's bound: 0 none, 1 stays >= kDiffusionBound, 2 stays <= -kDiffusionBound.
  std::array<std::vector<int64_t>, 2> free_voxels;
  std::array<std::vector<uint8_t>, 2> bounds;
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const int64_t index = i + static_cast<int64_t>(nx) * (j + static_cast<int64_t>(ny) * k);
        const int64_t padded = padded_of(i, j, k);
        if (!near[padded] || weight[index] > 0) continue;
        const float f = (*field)[padded];
        const uint8_t bound = f > 0 ? 1 : ((state[index] & kSeenEmpty) ? 2 : 0);
        free_voxels[(i + j + k) & 1].push_back(padded);
        bounds[(i + j + k) & 1].push_back(bound);
      }
    }
  }
  near = {};
  const int64_t sx = 1, sy = px, sz = static_cast<int64_t>(px) * py;
  const float omega = static_cast<float>(options.diffusion_relaxation);
  float last_change = 0;
  for (int sweep = 0; sweep < options.diffusion_iterations; ++sweep) {
    float change = 0;
    for (int colour = 0; colour < 2; ++colour) {
      const std::vector<int64_t>& list = free_voxels[colour];
      const std::vector<uint8_t>& bound = bounds[colour];
      const int64_t count = static_cast<int64_t>(list.size());
      float* f = field->data();
#pragma omp parallel for num_threads(threads) schedule(static) reduction(max : change)
      for (int64_t n = 0; n < count; ++n) {
        const int64_t p = list[n];  // never on the padding: its neighbours are inside the padded grid
        const float mean = (f[p - sx] + f[p + sx] + f[p - sy] + f[p + sy] + f[p - sz] + f[p + sz]) / 6.0f;
        float value = f[p] + omega * (mean - f[p]);
        if (bound[n] == 1) value = std::max(value, kDiffusionBound);
        if (bound[n] == 2) value = std::min(value, -kDiffusionBound);
        change = std::max(change, std::abs(value - f[p]));
        f[p] = value;
      }
    }
    last_change = change;
    stats->diffusion_sweeps = sweep + 1;
    if (change < kDiffusionTolerance) break;
  }
  // The unseen voxels the diffusion took outside (all were inside, at -1, before it).
  std::vector<std::pair<float, int64_t>> to_empty;
  for (int colour = 0; colour < 2; ++colour) {
    for (size_t n = 0; n < free_voxels[colour].size(); ++n) {
      const int64_t p = free_voxels[colour][n];
      if (bounds[colour][n] == 0 && (*field)[p] > 0) to_empty.emplace_back((*field)[p], p);
    }
  }
  stats->diffused = static_cast<int64_t>(free_voxels[0].size() + free_voxels[1].size());
  stats->diffused_to_empty = static_cast<int64_t>(to_empty.size());
  stats->diffusion_last_change = last_change;
  if (!options.diffusion_keeps_topology) return;
  // Keep the fill's topology: from the sides before the diffusion, move the voxels it took outside one at a time,
  // the farthest outside first, and only while each move is simple (IsSimpleSample); repeat until none moves.
  // A voxel that cannot move stays just inside.
  std::sort(to_empty.begin(), to_empty.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [value, p] : to_empty) (*field)[p] = -kDiffusionBound;
  std::array<int64_t, 14> offsets;
  for (int n = 0; n < 14; ++n) offsets[n] = kNeighbours[n][0] * sx + kNeighbours[n][1] * sy + kNeighbours[n][2] * sz;
  std::vector<uint8_t> moved(to_empty.size(), 0);
  int64_t moved_count = 0;
  for (bool any = true; any;) {
    any = false;
    for (size_t n = 0; n < to_empty.size(); ++n) {
      if (moved[n]) continue;
      const int64_t p = to_empty[n].second;
      uint32_t inside = 0;
      for (int b = 0; b < 14; ++b) inside |= static_cast<uint32_t>((*field)[p + offsets[b]] < 0) << b;
      if (!IsSimpleSample(inside)) continue;
      (*field)[p] = to_empty[n].first;
      moved[n] = 1;
      ++moved_count;
      any = true;
    }
  }
  stats->diffusion_kept_inside = stats->diffused_to_empty - moved_count;
}

// Makes the solid (F < 0) a ball: only its largest 14-connected part is kept (the others are set just outside),
// then the outside is grown from the padding, the voxel of greatest F first, through voxels with F >= 0 and only
// by simple voxels (IsSimpleSample). The grown outside is connected and the solid left stays contractible, so
// its surface is a sphere. Voxels with F >= 0 the growth could not reach or not take (the caps of handles, the
// cavities) are set just inside. The grid is the padded one (its border is outside).
void MakeGenusZero(int px, int py, int pz, std::vector<float>* field, TsdfStats* stats) {
  const int64_t sx = 1, sy = px, sz = static_cast<int64_t>(px) * py;
  const int64_t total = sz * pz;
  std::array<int64_t, 14> offsets;
  for (int n = 0; n < 14; ++n) offsets[n] = kNeighbours[n][0] * sx + kNeighbours[n][1] * sy + kNeighbours[n][2] * sz;
  auto on_border = [&](int64_t p) {
    const int64_t i = p % sy, j = (p / sy) % py, k = p / sz;
    return i == 0 || j == 0 || k == 0 || i == px - 1 || j == py - 1 || k == pz - 1;
  };
  std::vector<float>& f = *field;
  // The solid's parts (the padding is never solid, so every neighbour of a solid voxel is in the grid).
  std::vector<int32_t> part(static_cast<size_t>(total), -1);
  std::vector<int64_t> part_size, stack;
  for (int64_t seed = 0; seed < total; ++seed) {
    if (!(f[seed] < 0) || part[seed] >= 0) continue;
    const int32_t id = static_cast<int32_t>(part_size.size());
    int64_t size = 0;
    part[seed] = id;
    stack.push_back(seed);
    while (!stack.empty()) {
      const int64_t p = stack.back();
      stack.pop_back();
      ++size;
      for (const int64_t d : offsets) {
        const int64_t q = p + d;
        if (f[q] < 0 && part[q] < 0) {
          part[q] = id;
          stack.push_back(q);
        }
      }
    }
    part_size.push_back(size);
  }
  if (part_size.empty()) return;
  const int32_t largest =
      static_cast<int32_t>(std::max_element(part_size.begin(), part_size.end()) - part_size.begin());
  for (int64_t p = 0; p < total; ++p) {
    if (part[p] >= 0 && part[p] != largest) {
      f[p] = kDiffusionBound;
      ++stats->genus_zero_dropped;
    }
  }
  part = {};
  // Grow the outside. outside: 1 once taken (the border from the start); queued: waiting in `order`.
  std::vector<uint8_t> outside(static_cast<size_t>(total), 0), queued(static_cast<size_t>(total), 0);
  // The greatest F first: voxels at F = 1 (the most there is: empty space) in a first-in first-out queue, which
  // is served before the heap of the others.
  std::deque<int64_t> empty_order;
  std::priority_queue<std::pair<float, int64_t>> order;
  auto enqueue = [&](int64_t q) {
    queued[q] = 1;
    if (f[q] >= 1.0f) {
      empty_order.push_back(q);
    } else {
      order.emplace(f[q], q);
    }
  };
  for (int64_t p = 0; p < total; ++p) {
    if (on_border(p)) outside[p] = 1;
  }
  auto push_neighbours = [&](int64_t p) {
    for (const int64_t d : offsets) {
      const int64_t q = p + d;
      if (q < 0 || q >= total || outside[q] || queued[q] || f[q] < 0) continue;
      enqueue(q);
    }
  };
  for (int64_t p = 0; p < total; ++p) {
    if (outside[p]) continue;
    for (const int64_t d : offsets) {
      const int64_t q = p + d;
      if (q >= 0 && q < total && outside[q] && !(f[p] < 0) && !queued[p]) enqueue(p);
    }
  }
  while (!empty_order.empty() || !order.empty()) {
    int64_t p;
    if (!empty_order.empty()) {
      p = empty_order.front();
      empty_order.pop_front();
    } else {
      p = order.top().second;
      order.pop();
    }
    queued[p] = 0;
    uint32_t inside = 0;
    for (int b = 0; b < 14; ++b) inside |= static_cast<uint32_t>(!outside[p + offsets[b]]) << b;
    if (!IsSimpleSample(inside)) continue;  // taken later if a neighbour's move makes it simple
    outside[p] = 1;
    push_neighbours(p);
  }
  for (int64_t p = 0; p < total; ++p) {
    if (!outside[p] && !(f[p] < 0)) {
      f[p] = -kDiffusionBound;
      ++stats->genus_zero_kept_inside;
    }
  }
}

}  // namespace

std::string TsdfOptions::Check() const {
  STRIA_CHECK_OPTION_GT(voxel_mm, 0.0);
  STRIA_CHECK_OPTION_GE(truncation_mm, 0.0);
  STRIA_CHECK_OPTION_GE(min_component_fraction, 0.0);
  STRIA_CHECK_OPTION_LE(min_component_fraction, 1.0);
  STRIA_CHECK_OPTION_GE(fill_closing_voxels, 0);
  STRIA_CHECK_OPTION_GE(fill_closing_observed_voxels, 0);
  STRIA_CHECK_OPTION_GE(support_band_mm, 0.0);
  STRIA_CHECK_OPTION_GE(diffusion_iterations, 0);
  STRIA_CHECK_OPTION_GE(diffusion_band_voxels, 1);
  STRIA_CHECK_OPTION_GT(diffusion_relaxation, 0.0);
  STRIA_CHECK_OPTION_LT(diffusion_relaxation, 2.0);
  STRIA_CHECK_OPTION_GE(threads, 0);
  return {};
}

TriangleMesh ExtractZeroLevel(const std::vector<float>& values, int nx, int ny, int nz,
                              const Eigen::Vector3d& origin, double voxel_mm, const std::vector<uint8_t>* measured,
                              std::vector<uint8_t>* vertex_measured) {
  STRIA_CHECK(!measured || measured->size() == values.size());
  if (vertex_measured) vertex_measured->clear();
  STRIA_CHECK(nx >= 2 && ny >= 2 && nz >= 2) << nx << "x" << ny << "x" << nz;
  STRIA_CHECK_EQ(values.size(), static_cast<size_t>(nx) * ny * nz);
  const int64_t sx = 1, sy = nx, sz = static_cast<int64_t>(nx) * ny;
  auto value = [&](int64_t index) {
    const float f = values[index];
    return f == 0.0f ? 1e-6f : f;  // no sample exactly on the level: keeps the surface a manifold
  };
  TriangleMesh mesh;
  std::unordered_map<uint64_t, int> vertex_of_edge;
  // The vertex on the edge from grid sample p to p + d (d a 0/1 offset, not zero), created once.
  auto edge_vertex = [&](int64_t p, int d, float fp, float fq) {
    const uint64_t key = static_cast<uint64_t>(p) * 7 + static_cast<uint64_t>(d - 1);
    auto [it, inserted] = vertex_of_edge.emplace(key, static_cast<int>(mesh.vertices.size()));
    if (inserted) {
      const int64_t k = p / sz, j = (p % sz) / sy, i = p % sy;
      const double t = static_cast<double>(fp) / (static_cast<double>(fp) - static_cast<double>(fq));
      const Eigen::Vector3d offset((d & 1) ? t : 0.0, (d & 2) ? t : 0.0, (d & 4) ? t : 0.0);
      mesh.vertices.push_back(origin + voxel_mm * (Eigen::Vector3d(i, j, k) + offset));
      if (measured && vertex_measured) {
        const int64_t q = p + ((d & 1) ? sx : 0) + ((d & 2) ? sy : 0) + ((d & 4) ? sz : 0);
        vertex_measured->push_back((*measured)[p] && (*measured)[q]);
      }
    }
    return it->second;
  };
  for (int k = 0; k + 1 < nz; ++k) {
    for (int j = 0; j + 1 < ny; ++j) {
      for (int i = 0; i + 1 < nx; ++i) {
        const int64_t base = i * sx + j * sy + k * sz;
        std::array<float, 8> f;
        int negative = 0;
        for (int c = 0; c < 8; ++c) {
          f[c] = value(base + (c & 1) * sx + ((c >> 1) & 1) * sy + ((c >> 2) & 1) * sz);
          negative += f[c] < 0;
        }
        if (negative == 0 || negative == 8) continue;
        for (const std::array<int, 4>& tet : kTetrahedra) {
          std::array<int, 4> inside, outside;
          int num_in = 0, num_out = 0;
          for (int c : tet) {
            if (f[c] < 0) {
              inside[num_in++] = c;
            } else {
              outside[num_out++] = c;
            }
          }
          if (num_in == 0 || num_out == 0) continue;
          // Along a monotone path every pair of corners differs by a 0/1 offset in one direction.
          auto vertex = [&](int a, int b) {
            const int lo = std::min(a, b), hi = std::max(a, b);  // lo's bits are a subset of hi's
            const int64_t p = base + (lo & 1) * sx + ((lo >> 1) & 1) * sy + ((lo >> 2) & 1) * sz;
            return edge_vertex(p, hi - lo, f[lo], f[hi]);
          };
          auto corner = [](int c) { return Eigen::Vector3d(c & 1, (c >> 1) & 1, (c >> 2) & 1); };
          Eigen::Vector3d in_centre = Eigen::Vector3d::Zero(), out_centre = Eigen::Vector3d::Zero();
          for (int n = 0; n < num_in; ++n) in_centre += corner(inside[n]) / num_in;
          for (int n = 0; n < num_out; ++n) out_centre += corner(outside[n]) / num_out;
          const Eigen::Vector3d outward = out_centre - in_centre;
          auto emit = [&](int a, int b, int c) {
            const Eigen::Vector3d normal =
                (mesh.vertices[b] - mesh.vertices[a]).cross(mesh.vertices[c] - mesh.vertices[a]);
            if (normal.dot(outward) < 0) std::swap(b, c);
            mesh.faces.emplace_back(a, b, c);
          };
          if (num_in == 1 || num_out == 1) {
            const bool lone_inside = num_in == 1;
            const int lone = lone_inside ? inside[0] : outside[0];
            const std::array<int, 4>& others = lone_inside ? outside : inside;
            emit(vertex(lone, others[0]), vertex(lone, others[1]), vertex(lone, others[2]));
          } else {
            const int ac = vertex(inside[0], outside[0]), ad = vertex(inside[0], outside[1]);
            const int bd = vertex(inside[1], outside[1]), bc = vertex(inside[1], outside[0]);
            emit(ac, ad, bd);
            emit(ac, bd, bc);
          }
        }
      }
    }
  }
  return mesh;
}

int DropSmallComponents(TriangleMesh* mesh, double min_fraction, int* kept, std::vector<uint8_t>* vertex_flags) {
  STRIA_CHECK(!vertex_flags || vertex_flags->size() == mesh->vertices.size());
  const int num_vertices = static_cast<int>(mesh->vertices.size());
  std::vector<int> parent(num_vertices);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  };
  for (const Eigen::Vector3i& face : mesh->faces) {
    for (int k = 1; k < 3; ++k) {
      const int a = find(face(0)), b = find(face(k));
      if (a != b) parent[a] = b;
    }
  }
  std::unordered_map<int, int64_t> faces_of_root;
  for (const Eigen::Vector3i& face : mesh->faces) ++faces_of_root[find(face(0))];
  int64_t largest = 0;
  for (const auto& [root, count] : faces_of_root) largest = std::max(largest, count);
  int dropped = 0, kept_count = 0;
  std::unordered_map<int, bool> keep_root;
  for (const auto& [root, count] : faces_of_root) {
    const bool keep = static_cast<double>(count) >= min_fraction * static_cast<double>(largest);
    keep_root[root] = keep;
    (keep ? kept_count : dropped) += 1;
  }
  if (kept) *kept = kept_count;
  if (dropped == 0) return 0;
  std::vector<int> new_index(num_vertices, -1);
  TriangleMesh out;
  std::vector<uint8_t> flags;
  for (const Eigen::Vector3i& face : mesh->faces) {
    if (!keep_root[find(face(0))]) continue;
    Eigen::Vector3i mapped;
    for (int k = 0; k < 3; ++k) {
      int& index = new_index[face(k)];
      if (index < 0) {
        index = static_cast<int>(out.vertices.size());
        out.vertices.push_back(mesh->vertices[face(k)]);
        if (vertex_flags) flags.push_back((*vertex_flags)[face(k)]);
      }
      mapped(k) = index;
    }
    out.faces.push_back(mapped);
  }
  *mesh = std::move(out);
  if (vertex_flags) *vertex_flags = std::move(flags);
  return dropped;
}

TriangleMesh FuseTsdf(const std::vector<TsdfView>& views, const LensModel& camera, const Eigen::Vector3d& box_min,
                      const Eigen::Vector3d& box_max, const TsdfOptions& options, const CarveContains& carve,
                      TsdfStats* stats_out, std::vector<uint8_t>* vertex_observed) {
  ThrowIfInvalid(options, "TsdfOptions");
  if (!(box_max.array() > box_min.array()).all()) {
    ThrowInputError("fusion box", "the working box is empty", "Give a box with max > min on every axis");
  }
  for (const TsdfView& view : views) {
    STRIA_CHECK(view.depth.type() == CV_32FC1 && view.depth.cols == camera.width && view.depth.rows == camera.height)
        << "depth map " << view.depth.cols << "x" << view.depth.rows << " for a camera of " << camera.width << "x"
        << camera.height;
    STRIA_CHECK(view.weight.type() == CV_32FC1 && view.weight.size() == view.depth.size());
    STRIA_CHECK(view.points.type() == CV_32FC3 && view.points.size() == view.depth.size());
    STRIA_CHECK(view.normals.type() == CV_32FC3 && view.normals.size() == view.depth.size());
  }
  const double voxel = options.voxel_mm;
  const double truncation = options.truncation_mm > 0 ? options.truncation_mm : 4 * voxel;
  const double free_space_margin = options.free_space_margin_mm < 0 ? truncation : options.free_space_margin_mm;
  const Eigen::Vector3d extent = box_max - box_min;
  const int nx = static_cast<int>(std::ceil(extent.x() / voxel)) + 1;
  const int ny = static_cast<int>(std::ceil(extent.y() / voxel)) + 1;
  const int nz = static_cast<int>(std::ceil(extent.z() / voxel)) + 1;
  const double total = static_cast<double>(nx + 2) * (ny + 2) * (nz + 2);
  if (total > static_cast<double>(std::numeric_limits<int32_t>::max())) {
    ThrowInputError("fusion box", "a grid of " + std::to_string(nx) + "x" + std::to_string(ny) + "x" +
                                      std::to_string(nz) + " voxels of " + std::to_string(voxel) +
                                      " mm is too large",
                    "Use a larger voxel_mm or a smaller box");
  }
  const int64_t num_voxels = static_cast<int64_t>(nx) * ny * nz;
  TsdfStats stats;
  stats.voxels = num_voxels;
  std::vector<float> tsdf(num_voxels, 0.0f), weight(num_voxels, 0.0f);
  std::vector<uint8_t> state(num_voxels, 0);
  stats.memory_mb = (static_cast<double>(num_voxels) * 9 + total * 4) / (1024.0 * 1024.0);

  const auto integrate_start = std::chrono::steady_clock::now();
  const double max_r2 = MaxNormalisedRadius2(camera);
  const int threads = NumThreads(options.threads);
  for (const TsdfView& view : views) {
    const Eigen::Matrix3d rotation = view.camera_from_turntable.rotation;
    const Eigen::Vector3d translation = view.camera_from_turntable.translation;
    // Along a row of the grid the voxel's camera coordinates are row_start + i * step. Scalar code: the
    // sanitizer builds do not inline Eigen's small expressions, and this loop runs voxels x views times.
    const Eigen::Vector3d step = voxel * rotation.col(0);
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (int k = 0; k < nz; ++k) {
      for (int j = 0; j < ny; ++j) {
        const Eigen::Vector3d row_start = rotation * (box_min + voxel * Eigen::Vector3d(0, j, k)) + translation;
        const double x0 = row_start.x(), y0 = row_start.y(), z0 = row_start.z();
        const double sx = step.x(), sy = step.y(), sz = step.z();
        for (int i = 0; i < nx; ++i) {
          const double xx = x0 + i * sx, xy = y0 + i * sy, xz = z0 + i * sz;
          if (!(xz > 0)) continue;
          const double nx2 = xx / xz, ny2 = xy / xz;
          if (nx2 * nx2 + ny2 * ny2 > max_r2) continue;
          const Eigen::Vector3d xc(xx, xy, xz);
          Eigen::Vector2d pixel;
          if (!camera.Project(xc, &pixel)) continue;
          // The nearest pixel (lround's but at exact halves; its libm call was 1.6 % of pipeline/fuse_scan_test
          // in Release). The radius test above bounds the pixel, so the casts are defined.
          const int u = static_cast<int>(std::floor(pixel.x() + 0.5));
          const int v = static_cast<int>(std::floor(pixel.y() + 0.5));
          if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
          const float d = view.depth.at<float>(v, u);
          if (!std::isfinite(d)) continue;
          const double ray_length = std::sqrt(xx * xx + xy * xy + xz * xz);
          const double sdf = (static_cast<double>(d) - xz) * ray_length / xz;
          const int64_t index = i + static_cast<int64_t>(nx) * (j + static_cast<int64_t>(ny) * k);
          if (sdf > truncation) {
            state[index] |= kSeenEmpty;
            continue;
          }
          if (sdf < -truncation) continue;
          const float w = view.weight.at<float>(v, u);
          if (!(w > 0)) {
            if (sdf > free_space_margin) state[index] |= kSeenEmpty;  // free-space evidence only
            continue;
          }
          const cv::Vec3f& p = view.points.at<cv::Vec3f>(v, u);
          const cv::Vec3f& n = view.normals.at<cv::Vec3f>(v, u);
          const double plane = static_cast<double>(n[0]) * (xx - static_cast<double>(p[0])) +
                               static_cast<double>(n[1]) * (xy - static_cast<double>(p[1])) +
                               static_cast<double>(n[2]) * (xz - static_cast<double>(p[2]));
          const float value = static_cast<float>(std::clamp(plane / truncation, -1.0, 1.0));
          const float old_w = weight[index];
          tsdf[index] = (tsdf[index] * old_w + value * w) / (old_w + w);
          weight[index] = old_w + w;
        }
      }
    }
  }
  stats.integrate_seconds = SecondsSince(integrate_start);

  const auto extract_start = std::chrono::steady_clock::now();
  // The field, padded by one sample of empty space on every side.
  const int px = nx + 2, py = ny + 2, pz = nz + 2;
  std::vector<float> field(static_cast<size_t>(px) * py * pz, 1.0f);
  std::vector<uint8_t> measured(vertex_observed ? field.size() : 0, 0);
  int64_t observed = 0, empty = 0, unseen = 0, filled = 0;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : observed, empty, unseen, filled)
  for (int k = 0; k < nz; ++k) {
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        const int64_t index = i + static_cast<int64_t>(nx) * (j + static_cast<int64_t>(ny) * k);
        float f = 1.0f;
        if (weight[index] > 0) {
          f = tsdf[index];
          ++observed;
        } else if (state[index] & kSeenEmpty) {
          ++empty;
        } else {
          ++unseen;
          if (options.fill_holes && (!carve || carve(box_min + voxel * Eigen::Vector3d(i, j, k)))) {
            f = -1.0f;
            ++filled;
          }
        }
        const int64_t padded = (i + 1) + static_cast<int64_t>(px) * ((j + 1) + static_cast<int64_t>(py) * (k + 1));
        field[padded] = f;
        if (vertex_observed) measured[padded] = weight[index] > 0;
      }
    }
  }
  if (options.fill_holes && options.support_band_mm > 0) {
    const int top = std::min(nz - 1, static_cast<int>(std::ceil(options.support_band_mm / voxel)));
    int64_t unsupported = 0;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : unsupported)
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        auto padded_of = [&](int k) {
          return (i + 1) + static_cast<int64_t>(px) * ((j + 1) + static_cast<int64_t>(py) * (k + 1));
        };
        if (field[padded_of(top)] < 0) continue;
        for (int k = 0; k < top; ++k) {
          const int64_t index = i + static_cast<int64_t>(nx) * (j + static_cast<int64_t>(ny) * k);
          const bool filled_voxel = !(weight[index] > 0) && !(state[index] & kSeenEmpty) && field[padded_of(k)] < 0;
          if (!filled_voxel) continue;
          field[padded_of(k)] = 1.0f;
          ++unsupported;
        }
      }
    }
    stats.unsupported = unsupported;
  }
  if (options.fill_holes && options.fill_closing_voxels > 0) {
    // Close the solid; flip only seen-through voxels without TSDF weight (never the measured band or padding).
    std::vector<uint8_t> solid(field.size());
    for (size_t n = 0; n < field.size(); ++n) solid[n] = field[n] < 0;
    // The measured band's closing (its own radius, from the same solid).
    const int observed_radius = options.fill_closing_observed_voxels;
    std::vector<uint8_t> solid_observed;
    if (observed_radius > 0) {
      solid_observed = solid;
      BoxFilter(&solid_observed, px, py, pz, observed_radius, true, threads);
      BoxFilter(&solid_observed, px, py, pz, observed_radius, false, threads);
    }
    BoxFilter(&solid, px, py, pz, options.fill_closing_voxels, true, threads);
    BoxFilter(&solid, px, py, pz, options.fill_closing_voxels, false, threads);
    int64_t closed = 0, closed_observed = 0;
#pragma omp parallel for num_threads(threads) schedule(static) reduction(+ : closed, closed_observed)
    for (int k = 0; k < nz; ++k) {
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) {
          const int64_t index = i + static_cast<int64_t>(nx) * (j + static_cast<int64_t>(ny) * k);
          const int64_t padded =
              (i + 1) + static_cast<int64_t>(px) * ((j + 1) + static_cast<int64_t>(py) * (k + 1));
          if (solid[padded] && field[padded] > 0 && !(weight[index] > 0)) {
            field[padded] = -1.0f;
            ++closed;
          } else if (observed_radius > 0 && solid_observed[padded] && field[padded] > 0) {
            field[padded] = -1e-3f;  // just inside: the surface moves by less than a voxel
            ++closed_observed;
          }
        }
      }
    }
    stats.closed = closed;
    stats.closed_observed = closed_observed;
  }
  if (options.fill_holes && options.diffusion_iterations > 0) {
    const auto diffusion_start = std::chrono::steady_clock::now();
    DiffuseFill(weight, state, nx, ny, nz, options, threads, &field, &stats);
    stats.diffusion_seconds = SecondsSince(diffusion_start);
  }
  if (options.fill_holes && options.genus_zero) {
    const auto genus_start = std::chrono::steady_clock::now();
    MakeGenusZero(px, py, pz, &field, &stats);
    stats.genus_zero_seconds = SecondsSince(genus_start);
  }
  stats.observed = observed;
  stats.empty = empty;
  stats.unseen = unseen;
  stats.filled = filled;
  tsdf = {};
  weight = {};
  state = {};
  TriangleMesh mesh = ExtractZeroLevel(field, px, py, pz, box_min - Eigen::Vector3d::Constant(voxel), voxel,
                                       vertex_observed ? &measured : nullptr, vertex_observed);
  field = {};
  measured = {};
  stats.components_dropped =
      DropSmallComponents(&mesh, options.min_component_fraction, &stats.components_kept, vertex_observed);
  stats.extract_seconds = SecondsSince(extract_start);
  if (stats_out) *stats_out = stats;
  return mesh;
}

}  // namespace stria
