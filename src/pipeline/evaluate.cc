#include "pipeline/evaluate.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "util/error.h"

namespace stria {
namespace {

constexpr double kGrossErrorPx = 1.0;
constexpr int kMinSurfacePoints = 100;

double Rms(const std::vector<double>& values) {
  if (values.empty()) return NAN;
  double sum = 0;
  for (const double v : values) sum += v * v;
  return std::sqrt(sum / static_cast<double>(values.size()));
}

double Percentile(std::vector<double> values, double fraction) {
  if (values.empty()) return NAN;
  for (double& v : values) v = std::abs(v);
  const size_t k = std::min(values.size() - 1, static_cast<size_t>(fraction * static_cast<double>(values.size())));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(k), values.end());
  return values[k];
}

SurfaceEvaluation EvaluateSurface(const ScenePrimitive& primitive, const std::vector<Eigen::Vector3d>& points) {
  SurfaceEvaluation result;
  result.surface_id = primitive.surface_id;
  result.kind = primitive.kind;
  result.points = static_cast<int>(points.size());
  std::vector<double> distances;
  distances.reserve(points.size());
  if (primitive.kind == "plane") {
    for (const Eigen::Vector3d& p : points) distances.push_back(primitive.normal.dot(p) - primitive.offset);
    result.fit_rms_mm = FitPlane(points).rms_mm;
  } else if (primitive.kind == "sphere") {
    for (const Eigen::Vector3d& p : points) distances.push_back((p - primitive.center).norm() - primitive.radius);
    const SphereFit fit = FitSphere(points);
    result.fit_rms_mm = fit.rms_mm;
    result.radius_error_mm = fit.radius - primitive.radius;
  }
  result.truth_rms_mm = Rms(distances);
  return result;
}

}  // namespace

Evaluation EvaluateAgainstTruth(const CodeMap& codes, const DepthResult& depth, const GroundTruth& truth) {
  STRIA_CHECK(codes.label.size() == truth.label.size()) << "code map and truth differ in size";
  Evaluation result;
  std::vector<double> u_errors, v_errors, z_errors;
  int gross = 0;
  std::map<int, std::vector<Eigen::Vector3d>> surface_points;
  const bool has_surface_ids = !truth.surface_id.empty();
  const bool has_mixed = !truth.mixed.empty();
  for (int y = 0; y < truth.label.rows; ++y) {
    for (int x = 0; x < truth.label.cols; ++x) {
      const bool decoded = codes.label.at<uint8_t>(y, x) == static_cast<uint8_t>(CodeLabel::kValid);
      if (has_mixed && truth.mixed.at<uint8_t>(y, x) != 0) {
        ++result.mixed_pixels;
        result.decoded_mixed_pixels += decoded ? 1 : 0;
        continue;
      }
      const bool lit = truth.label.at<uint8_t>(y, x) == static_cast<uint8_t>(TruthLabel::kLit);
      result.lit_pixels += lit ? 1 : 0;
      if (!decoded) continue;
      ++result.decoded_pixels;
      const float true_u = truth.u.at<float>(y, x);
      const float true_v = truth.v.at<float>(y, x);
      if (!std::isfinite(true_u) || !std::isfinite(true_v)) {  // decoded where the camera sees nothing
        ++gross;
        continue;
      }
      bool is_gross = false;
      if (codes.HasU()) {
        const double e = static_cast<double>(codes.u.at<float>(y, x) - true_u);
        is_gross |= std::abs(e) > kGrossErrorPx;
        if (lit) u_errors.push_back(e);
      }
      if (codes.HasV()) {
        const double e = static_cast<double>(codes.v.at<float>(y, x) - true_v);
        is_gross |= std::abs(e) > kGrossErrorPx;
        if (lit) v_errors.push_back(e);
      }
      gross += is_gross ? 1 : 0;
      result.decoded_lit_pixels += lit ? 1 : 0;
      if (!lit || depth.depth.empty()) continue;
      const float z = depth.depth.at<float>(y, x);
      if (!std::isfinite(z)) continue;
      z_errors.push_back(static_cast<double>(z - truth.depth.at<float>(y, x)));
      if (has_surface_ids) {
        const cv::Vec3f p = depth.points.at<cv::Vec3f>(y, x);
        surface_points[truth.surface_id.at<uint16_t>(y, x)].emplace_back(p[0], p[1], p[2]);
      }
    }
  }
  result.coverage = result.lit_pixels > 0 ? static_cast<double>(result.decoded_lit_pixels) / result.lit_pixels : 0;
  result.gross_error_rate = result.decoded_pixels > 0 ? static_cast<double>(gross) / result.decoded_pixels : 0;
  result.u_rms_px = Rms(u_errors);
  result.v_rms_px = Rms(v_errors);
  result.u_p95_px = Percentile(u_errors, 0.95);
  result.v_p95_px = Percentile(v_errors, 0.95);
  result.depth_points = static_cast<int>(z_errors.size());
  result.depth_rms_mm = Rms(z_errors);
  result.depth_p95_mm = Percentile(z_errors, 0.95);
  if (!z_errors.empty()) {
    double sum = 0;
    for (const double e : z_errors) sum += e;
    result.depth_bias_mm = sum / static_cast<double>(z_errors.size());
  }
  for (const ScenePrimitive& primitive : truth.primitives) {
    const auto it = surface_points.find(primitive.surface_id);
    if (it == surface_points.end() || static_cast<int>(it->second.size()) < kMinSurfacePoints) continue;
    result.surfaces.push_back(EvaluateSurface(primitive, it->second));
  }
  return result;
}

}  // namespace stria
