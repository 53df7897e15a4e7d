#include "carve/evaluate_model.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

DistanceSummary Summarise(const std::vector<double>& distances, double tau) {
  DistanceSummary summary;
  summary.count = static_cast<int64_t>(distances.size());
  if (distances.empty()) {
    summary.mean_mm = kNan;
    summary.within_tau = kNan;
    return summary;
  }
  double sum = 0;
  int64_t within = 0;
  for (const double d : distances) {
    sum += d;
    within += d <= tau ? 1 : 0;
  }
  summary.mean_mm = sum / static_cast<double>(distances.size());
  summary.within_tau = static_cast<double>(within) / static_cast<double>(distances.size());
  return summary;
}

double FScore(double precision, double recall) {
  if (!(precision + recall > 0)) return 0;
  return 2 * precision * recall / (precision + recall);
}

}  // namespace

std::vector<Eigen::Vector3d> SampleSurface(const TriangleMesh& mesh, double spacing_mm, uint64_t seed) {
  STRIA_CHECK_GT(spacing_mm, 0.0);
  std::vector<double> cumulative;
  cumulative.reserve(mesh.faces.size());
  double area = 0;
  for (const Eigen::Vector3i& face : mesh.faces) {
    const Eigen::Vector3d& a = mesh.vertices[static_cast<size_t>(face[0])];
    area += 0.5 * (mesh.vertices[static_cast<size_t>(face[1])] - a)
                      .cross(mesh.vertices[static_cast<size_t>(face[2])] - a)
                      .norm();
    cumulative.push_back(area);
  }
  std::vector<Eigen::Vector3d> samples;
  if (!(area > 0)) return samples;
  const int64_t count = std::max<int64_t>(1, std::llround(area / (spacing_mm * spacing_mm)));
  samples.reserve(static_cast<size_t>(count));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  for (int64_t s = 0; s < count; ++s) {
    const double pick = uniform(rng) * area;
    const size_t f = std::min(static_cast<size_t>(std::lower_bound(cumulative.begin(), cumulative.end(), pick) -
                                                  cumulative.begin()),
                              cumulative.size() - 1);
    const Eigen::Vector3i& face = mesh.faces[f];
    double r1 = uniform(rng), r2 = uniform(rng);
    if (r1 + r2 > 1) {
      r1 = 1 - r1;
      r2 = 1 - r2;
    }
    const Eigen::Vector3d& a = mesh.vertices[static_cast<size_t>(face[0])];
    samples.push_back(a + r1 * (mesh.vertices[static_cast<size_t>(face[1])] - a) +
                      r2 * (mesh.vertices[static_cast<size_t>(face[2])] - a));
  }
  return samples;
}

PointIndex::PointIndex(const std::vector<Eigen::Vector3d>& points) : points_(points), tree_(points, points, 8) {}

int PointIndex::Nearest(const Eigen::Vector3d& query, double max_distance_mm, double* distance) const {
  return tree_.Nearest(
      query, max_distance_mm,
      [&](int i) { return (points_[static_cast<size_t>(i)] - query).squaredNorm(); }, distance);
}

Eigen::Vector3d ClosestPointOnTriangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                                       const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return a + d1 / (d1 - d3) * ab;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return a + d2 / (d2 - d6) * ac;
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
  const double denominator = va + vb + vc;
  if (!(std::abs(denominator) > 0)) {
    const double da = ap.squaredNorm(), db = bp.squaredNorm(), dc = cp.squaredNorm();
    return da <= db && da <= dc ? a : (db <= dc ? b : c);
  }
  const double v = vb / denominator, w = vc / denominator;
  return a + v * ab + w * ac;
}

namespace {

BoxTree TriangleTree(const std::vector<Eigen::Vector3d>& corners) {
  const size_t n = corners.size() / 3;
  std::vector<Eigen::Vector3d> lower(n), upper(n);
  for (size_t f = 0; f < n; ++f) {
    lower[f] = corners[3 * f].cwiseMin(corners[3 * f + 1]).cwiseMin(corners[3 * f + 2]);
    upper[f] = corners[3 * f].cwiseMax(corners[3 * f + 1]).cwiseMax(corners[3 * f + 2]);
  }
  return BoxTree(lower, upper, 4);
}

std::vector<Eigen::Vector3d> Corners(const TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> corners;
  corners.reserve(3 * mesh.faces.size());
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face[k] >= 0 && static_cast<size_t>(face[k]) < mesh.vertices.size()) << "face index " << face[k];
      corners.push_back(mesh.vertices[static_cast<size_t>(face[k])]);
    }
  }
  return corners;
}

}  // namespace

TriangleIndex::TriangleIndex(const TriangleMesh& mesh) : corners_(Corners(mesh)), tree_(TriangleTree(corners_)) {}

int TriangleIndex::Nearest(const Eigen::Vector3d& query, double max_distance_mm, Eigen::Vector3d* closest,
                           double* distance) const {
  const int triangle = tree_.Nearest(
      query, max_distance_mm,
      [&](int f) {
        const size_t k = 3 * static_cast<size_t>(f);
        return (ClosestPointOnTriangle(query, corners_[k], corners_[k + 1], corners_[k + 2]) - query).squaredNorm();
      },
      distance);
  if (triangle >= 0 && closest) {
    const size_t k = 3 * static_cast<size_t>(triangle);
    *closest = ClosestPointOnTriangle(query, corners_[k], corners_[k + 1], corners_[k + 2]);
  }
  return triangle;
}

double TriangleIndex::Distance(const Eigen::Vector3d& query, double max_distance_mm) const {
  double distance = -1;
  return Nearest(query, max_distance_mm, nullptr, &distance) >= 0 ? distance : -1.0;
}

std::vector<uint8_t> ObservedSamples(const std::vector<Eigen::Vector3d>& samples, const LensModel& camera,
                                     const std::vector<TruthView>& views) {
  std::vector<uint8_t> observed(samples.size(), 0);
  for (const TruthView& view : views) {
    STRIA_CHECK(view.depth.type() == CV_32FC1 && view.label.type() == CV_8UC1);
    STRIA_CHECK(view.depth.cols == camera.width && view.depth.rows == camera.height);
#pragma omp parallel for schedule(static)
    for (int64_t s = 0; s < static_cast<int64_t>(samples.size()); ++s) {
      if (observed[static_cast<size_t>(s)]) continue;
      const Eigen::Vector3d p = view.camera_from_turntable * samples[static_cast<size_t>(s)];
      Eigen::Vector2d pixel;
      if (!camera.Project(p, &pixel) || !camera.InImage(pixel)) continue;
      const int x0 = static_cast<int>(std::floor(pixel.x())), y0 = static_cast<int>(std::floor(pixel.y()));
      double sum = 0, weights = 0;
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          const int x = x0 + dx, y = y0 + dy;
          if (x < 0 || y < 0 || x >= camera.width || y >= camera.height) continue;
          if (view.label.at<uint8_t>(y, x) != 2) continue;
          const double z = view.depth.at<float>(y, x);
          if (!std::isfinite(z)) continue;
          const double w = (dx ? pixel.x() - x0 : 1 - (pixel.x() - x0)) * (dy ? pixel.y() - y0 : 1 - (pixel.y() - y0));
          sum += w * z;
          weights += w;
        }
      }
      if (!(weights > 1e-6)) continue;
      const double tolerance = 0.2 + 3 * p.z() / camera.fx;
      if (std::abs(sum / weights - p.z()) <= tolerance) observed[static_cast<size_t>(s)] = 1;
    }
  }
  return observed;
}

std::string ModelEvaluationOptions::Check() const {
  STRIA_CHECK_OPTION_GT(sample_spacing_mm, 0.0);
  STRIA_CHECK_OPTION_GT(tau_mm, 0.0);
  STRIA_CHECK_OPTION_GT(max_distance_mm, tau_mm);
  return "";
}

std::vector<Eigen::Vector3d> TruthSamples(const TriangleMesh& truth, const ModelEvaluationOptions& options) {
  return SampleSurface(truth, options.sample_spacing_mm, options.seed + 1);
}

ModelMetrics EvaluateModel(const TriangleMesh& model, const TriangleMesh& truth,
                           const std::vector<uint8_t>& truth_observed, const ModelEvaluationOptions& options) {
  ThrowIfInvalid(options, "ModelEvaluationOptions");
  const std::vector<Eigen::Vector3d> model_samples = SampleSurface(model, options.sample_spacing_mm, options.seed);
  const std::vector<Eigen::Vector3d> truth_samples = TruthSamples(truth, options);
  if (model_samples.empty()) {
    ThrowInputError("model", "the model has no surface (no triangles with area)",
                    "Check the step that made it (an empty carve or fusion)");
  }
  STRIA_CHECK(!truth_samples.empty()) << "the truth mesh has no surface";
  STRIA_CHECK(truth_observed.empty() || truth_observed.size() == truth_samples.size())
      << truth_observed.size() << " flags for " << truth_samples.size() << " truth samples";
  const auto observed = [&](int i) { return truth_observed.empty() || truth_observed[static_cast<size_t>(i)]; };
  const TriangleIndex truth_surface(truth);
  const TriangleIndex model_surface(model);
  const PointIndex truth_index(truth_samples);
  const double cap = options.max_distance_mm;

  ModelMetrics metrics;
  metrics.model_samples = static_cast<int64_t>(model_samples.size());
  metrics.truth_samples = static_cast<int64_t>(truth_samples.size());
  // Model -> truth, split by the observed flag of the truth sample nearest to each model sample.
  std::vector<double> distances(model_samples.size(), cap);
  std::vector<int> nearest(model_samples.size(), -1);
#pragma omp parallel for schedule(dynamic, 256)
  for (int64_t i = 0; i < static_cast<int64_t>(model_samples.size()); ++i) {
    const Eigen::Vector3d& q = model_samples[static_cast<size_t>(i)];
    const double d = truth_surface.Distance(q, cap);
    distances[static_cast<size_t>(i)] = d >= 0 ? d : cap;
    double ignored = 0;
    nearest[static_cast<size_t>(i)] = truth_index.Nearest(q, cap, &ignored);
  }
  std::vector<double> seen, unseen;
  for (size_t i = 0; i < distances.size(); ++i) {
    (nearest[i] < 0 || observed(nearest[i]) ? seen : unseen).push_back(distances[i]);
  }
  metrics.accuracy = Summarise(distances, options.tau_mm);
  metrics.accuracy_observed = Summarise(seen, options.tau_mm);
  metrics.accuracy_unobserved = Summarise(unseen, options.tau_mm);

  // Truth -> model.
  distances.assign(truth_samples.size(), cap);
#pragma omp parallel for schedule(dynamic, 256)
  for (int64_t i = 0; i < static_cast<int64_t>(truth_samples.size()); ++i) {
    const double d = model_surface.Distance(truth_samples[static_cast<size_t>(i)], cap);
    distances[static_cast<size_t>(i)] = d >= 0 ? d : cap;
  }
  seen.clear();
  unseen.clear();
  for (size_t i = 0; i < distances.size(); ++i) (observed(static_cast<int>(i)) ? seen : unseen).push_back(distances[i]);
  metrics.truth_observed_samples = static_cast<int64_t>(seen.size());
  metrics.completeness = Summarise(distances, options.tau_mm);
  metrics.completeness_observed = Summarise(seen, options.tau_mm);
  metrics.completeness_unobserved = Summarise(unseen, options.tau_mm);
  metrics.chamfer_mm = (metrics.accuracy.mean_mm + metrics.completeness.mean_mm) / 2;
  metrics.fscore = FScore(metrics.accuracy.within_tau, metrics.completeness.within_tau);
  metrics.fscore_observed = FScore(metrics.accuracy_observed.within_tau, metrics.completeness_observed.within_tau);
  return metrics;
}

std::vector<uint8_t> SolidVoxels(const VoxelGrid& grid, const TriangleMesh& closed_mesh) {
  const int nx = grid.cells.x(), ny = grid.cells.y(), nz = grid.cells.z();
  std::vector<uint8_t> solid(static_cast<size_t>(grid.NumVoxels()), 0);
  std::vector<std::vector<double>> crossings(static_cast<size_t>(nx) * static_cast<size_t>(ny));
  const double offset = 1e-7 * grid.voxel_mm;
  // Column (i, j) is the line x = origin + (i + 0.5) voxel + offset, y likewise with 1.3 offset, along z.
  const auto column_x = [&](int i) { return grid.origin_mm.x() + (i + 0.5) * grid.voxel_mm + offset; };
  const auto column_y = [&](int j) { return grid.origin_mm.y() + (j + 0.5) * grid.voxel_mm + 1.3 * offset; };
  for (const Eigen::Vector3i& face : closed_mesh.faces) {
    const Eigen::Vector3d& a = closed_mesh.vertices[static_cast<size_t>(face[0])];
    const Eigen::Vector3d& b = closed_mesh.vertices[static_cast<size_t>(face[1])];
    const Eigen::Vector3d& c = closed_mesh.vertices[static_cast<size_t>(face[2])];
    const double min_x = std::min({a.x(), b.x(), c.x()}), max_x = std::max({a.x(), b.x(), c.x()});
    const double min_y = std::min({a.y(), b.y(), c.y()}), max_y = std::max({a.y(), b.y(), c.y()});
    const int i0 = std::max(0, static_cast<int>(std::floor((min_x - grid.origin_mm.x()) / grid.voxel_mm - 0.5)));
    const int i1 = std::min(nx - 1, static_cast<int>(std::ceil((max_x - grid.origin_mm.x()) / grid.voxel_mm)));
    const int j0 = std::max(0, static_cast<int>(std::floor((min_y - grid.origin_mm.y()) / grid.voxel_mm - 0.5)));
    const int j1 = std::min(ny - 1, static_cast<int>(std::ceil((max_y - grid.origin_mm.y()) / grid.voxel_mm)));
    // Barycentric coordinates of the column in the triangle's xy projection.
    const double det = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (det == 0) continue;  // vertical triangle: no column crosses it (the offset keeps lines off its plane)
    for (int j = j0; j <= j1; ++j) {
      for (int i = i0; i <= i1; ++i) {
        const double px = column_x(i) - a.x(), py = column_y(j) - a.y();
        const double u = (px * (c.y() - a.y()) - (c.x() - a.x()) * py) / det;
        const double v = ((b.x() - a.x()) * py - px * (b.y() - a.y())) / det;
        if (u < 0 || v < 0 || u + v > 1) continue;
        crossings[static_cast<size_t>(j) * static_cast<size_t>(nx) + static_cast<size_t>(i)].push_back(
            a.z() + u * (b.z() - a.z()) + v * (c.z() - a.z()));
      }
    }
  }
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      std::vector<double>& z = crossings[static_cast<size_t>(j) * static_cast<size_t>(nx) + static_cast<size_t>(i)];
      std::sort(z.begin(), z.end());
      size_t below = 0;
      for (int k = 0; k < nz; ++k) {
        const double zc = grid.origin_mm.z() + (k + 0.5) * grid.voxel_mm;
        while (below < z.size() && z[below] < zc) ++below;
        if (below % 2 == 1) solid[static_cast<size_t>(grid.Index(i, j, k))] = 1;
      }
    }
  }
  return solid;
}

CarveMetrics EvaluateCarve(const VoxelGrid& grid, const std::vector<VoxelState>& states,
                           const std::vector<Eigen::Vector3d>& truth_samples, const std::vector<uint8_t>& solid) {
  STRIA_CHECK_EQ(static_cast<int64_t>(states.size()), grid.NumVoxels());
  STRIA_CHECK_EQ(static_cast<int64_t>(solid.size()), grid.NumVoxels());
  CarveMetrics metrics;
  metrics.truth_samples = static_cast<int64_t>(truth_samples.size());
  for (const Eigen::Vector3d& sample : truth_samples) {
    Eigen::Vector3i voxel;
    if (!grid.Locate(sample, &voxel) ||
        states[static_cast<size_t>(grid.Index(voxel.x(), voxel.y(), voxel.z()))] != VoxelState::kUnknown) {
      ++metrics.samples_outside;
    }
  }
  metrics.containment = truth_samples.empty() ? 1.0
                                              : 1.0 - static_cast<double>(metrics.samples_outside) /
                                                          static_cast<double>(truth_samples.size());
  int64_t carve = 0, inside = 0, both = 0;
  for (size_t v = 0; v < states.size(); ++v) {
    const bool c = states[v] == VoxelState::kUnknown;
    carve += c ? 1 : 0;
    inside += solid[v] ? 1 : 0;
    both += c && solid[v] ? 1 : 0;
  }
  const double voxel = std::pow(grid.voxel_mm, 3);
  metrics.carve_volume_mm3 = static_cast<double>(carve) * voxel;
  metrics.solid_volume_mm3 = static_cast<double>(inside) * voxel;
  const int64_t either = carve + inside - both;
  metrics.iou = either > 0 ? static_cast<double>(both) / static_cast<double>(either) : 0.0;
  return metrics;
}

}  // namespace stria
