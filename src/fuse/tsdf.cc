#include "fuse/tsdf.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <unordered_map>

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

}  // namespace

std::string TsdfOptions::Check() const {
  STRIA_CHECK_OPTION_GT(voxel_mm, 0.0);
  STRIA_CHECK_OPTION_GE(truncation_mm, 0.0);
  STRIA_CHECK_OPTION_GE(min_component_fraction, 0.0);
  STRIA_CHECK_OPTION_LE(min_component_fraction, 1.0);
  STRIA_CHECK_OPTION_GE(fill_closing_voxels, 0);
  STRIA_CHECK_OPTION_GE(fill_closing_observed_voxels, 0);
  STRIA_CHECK_OPTION_GE(support_band_mm, 0.0);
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
#pragma omp parallel for num_threads(threads) schedule(dynamic, 1)
    for (int k = 0; k < nz; ++k) {
      for (int j = 0; j < ny; ++j) {
        for (int i = 0; i < nx; ++i) {
          const Eigen::Vector3d x = box_min + voxel * Eigen::Vector3d(i, j, k);
          const Eigen::Vector3d xc = rotation * x + translation;
          if (!(xc.z() > 0)) continue;
          if ((xc.head<2>() / xc.z()).squaredNorm() > max_r2) continue;
          Eigen::Vector2d pixel;
          if (!camera.Project(xc, &pixel)) continue;
          const int u = static_cast<int>(std::lround(pixel.x())), v = static_cast<int>(std::lround(pixel.y()));
          if (u < 0 || v < 0 || u >= camera.width || v >= camera.height) continue;
          const float d = view.depth.at<float>(v, u);
          if (!std::isfinite(d)) continue;
          const double sdf = (static_cast<double>(d) - xc.z()) * xc.norm() / xc.z();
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
          const double plane = static_cast<double>(n[0]) * (xc.x() - static_cast<double>(p[0])) +
                               static_cast<double>(n[1]) * (xc.y() - static_cast<double>(p[1])) +
                               static_cast<double>(n[2]) * (xc.z() - static_cast<double>(p[2]));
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
