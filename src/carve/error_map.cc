#include "carve/error_map.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "carve/evaluate_model.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/image_io.h"
#include "util/options.h"

namespace stria {
namespace {

void AppendBytes(const void* data, size_t size, std::string* bytes) {
  bytes->append(static_cast<const char*>(data), size);
}

void AppendFloat(double value, std::string* bytes) {
  const float f = static_cast<float>(value);
  AppendBytes(&f, sizeof(f), bytes);  // little-endian hosts (as the project's other binary writers)
}

}  // namespace

std::string ErrorMapOptions::Check() const {
  STRIA_CHECK_OPTION_GT(full_scale_mm, 0.0);
  STRIA_CHECK_OPTION_GE(max_distance_mm, full_scale_mm);
  STRIA_CHECK_OPTION_GE(view_size_px, 64);
  return "";
}

std::array<uint8_t, 3> ErrorColour(double distance_mm, double full_scale_mm) {
  STRIA_CHECK(distance_mm >= 0) << "distance " << distance_mm;
  STRIA_CHECK_GT(full_scale_mm, 0.0);
  // Blue (0, 0, 1) -> cyan (0, 1, 1) -> green (0, 1, 0) -> yellow (1, 1, 0) -> red (1, 0, 0), four equal steps.
  const double t = std::min(distance_mm / full_scale_mm, 1.0) * 4;
  double r = 0, g = 0, b = 0;
  if (t < 1) {
    g = t;
    b = 1;
  } else if (t < 2) {
    g = 1;
    b = 2 - t;
  } else if (t < 3) {
    r = t - 2;
    g = 1;
  } else {
    r = 1;
    g = 4 - t;
  }
  const auto byte = [](double x) { return static_cast<uint8_t>(std::lround(255 * x)); };
  return {byte(r), byte(g), byte(b)};
}

ErrorMap ComputeErrorMap(const TriangleMesh& model, const TriangleMesh& truth, const ErrorMapOptions& options) {
  ThrowIfInvalid(options, "ErrorMapOptions");
  STRIA_CHECK(!truth.faces.empty()) << "the truth mesh has no faces";
  const TriangleIndex truth_surface(truth);
  ErrorMap map;
  map.full_scale_mm = options.full_scale_mm;
  map.vertex_distance_mm.resize(model.vertices.size());
  map.vertex_colour.resize(model.vertices.size());
#pragma omp parallel for schedule(dynamic, 1024)
  for (int64_t v = 0; v < static_cast<int64_t>(model.vertices.size()); ++v) {
    const double d = truth_surface.Distance(model.vertices[static_cast<size_t>(v)], options.max_distance_mm);
    const double distance = d >= 0 ? d : options.max_distance_mm;
    map.vertex_distance_mm[static_cast<size_t>(v)] = distance;
    map.vertex_colour[static_cast<size_t>(v)] = ErrorColour(distance, options.full_scale_mm);
  }
  return map;
}

void WriteErrorMapPly(const std::string& path, const TriangleMesh& model, const ErrorMap& map) {
  STRIA_CHECK_EQ(map.vertex_colour.size(), model.vertices.size());
  STRIA_CHECK_EQ(map.vertex_distance_mm.size(), model.vertices.size());
  char scale[200];
  std::snprintf(scale, sizeof(scale),
                "comment colour = distance to the truth: blue 0, green %.4g mm, red >= %.4g mm (linear)\n",
                map.full_scale_mm / 2, map.full_scale_mm);
  std::string bytes = "ply\nformat binary_little_endian 1.0\ncomment written by stria (error map), units mm\n" +
                      std::string(scale) + "element vertex " + std::to_string(model.vertices.size()) +
                      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
                      "property uchar green\nproperty uchar blue\nproperty float error_mm\nelement face " +
                      std::to_string(model.faces.size()) + "\nproperty list uchar int vertex_indices\nend_header\n";
  bytes.reserve(bytes.size() + model.vertices.size() * 19 + model.faces.size() * 13);
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    for (int k = 0; k < 3; ++k) AppendFloat(model.vertices[v](k), &bytes);
    AppendBytes(map.vertex_colour[v].data(), 3, &bytes);
    AppendFloat(map.vertex_distance_mm[v], &bytes);
  }
  for (const Eigen::Vector3i& face : model.faces) {
    bytes.push_back(3);
    for (int k = 0; k < 3; ++k) {
      STRIA_CHECK(face(k) >= 0 && static_cast<size_t>(face(k)) < model.vertices.size()) << "face index " << face(k);
      const int32_t index = face(k);
      AppendBytes(&index, sizeof(index), &bytes);
    }
  }
  WriteFileAtomic(path, bytes);
}

cv::Mat RenderErrorView(const TriangleMesh& model, const ErrorMap& map, const Eigen::Vector3d& view_direction,
                        const Eigen::Vector3d& up, int size_px) {
  STRIA_CHECK_EQ(map.vertex_colour.size(), model.vertices.size());
  STRIA_CHECK_GE(size_px, 64);
  const Eigen::Vector3d forward = view_direction.normalized();
  const Eigen::Vector3d image_up = (up - up.dot(forward) * forward).normalized();
  STRIA_CHECK(image_up.allFinite()) << "up is parallel to the view direction";
  const Eigen::Vector3d right = forward.cross(image_up);
  const int bar_height = std::max(24, size_px / 16);
  const int draw = size_px - bar_height;
  cv::Mat image(size_px, size_px, CV_8UC3, cv::Scalar(255, 255, 255));
  if (model.vertices.empty()) return image;
  // Screen coordinates: x right, y down, depth along forward (smaller is nearer).
  std::vector<Eigen::Vector3d> screen(model.vertices.size());
  Eigen::Vector2d lo(std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity());
  Eigen::Vector2d hi = -lo;
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    const Eigen::Vector2d p(model.vertices[v].dot(right), model.vertices[v].dot(image_up));
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double extent = std::max((hi - lo).maxCoeff(), 1e-9);
  const double scale = 0.92 * draw / extent;
  const Eigen::Vector2d centre = (lo + hi) / 2;
  for (size_t v = 0; v < model.vertices.size(); ++v) {
    const double x = (model.vertices[v].dot(right) - centre.x()) * scale + size_px / 2.0;
    const double y = draw / 2.0 - (model.vertices[v].dot(image_up) - centre.y()) * scale;
    screen[v] = Eigen::Vector3d(x, y, model.vertices[v].dot(forward));
  }
  cv::Mat depth(draw, size_px, CV_64FC1, cv::Scalar(std::numeric_limits<double>::infinity()));
  for (const Eigen::Vector3i& face : model.faces) {
    const Eigen::Vector3d& a = screen[static_cast<size_t>(face[0])];
    const Eigen::Vector3d& b = screen[static_cast<size_t>(face[1])];
    const Eigen::Vector3d& c = screen[static_cast<size_t>(face[2])];
    const double area = (b.x() - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (b.y() - a.y());
    if (!(std::abs(area) > 1e-12)) continue;
    const Eigen::Vector3d& wa = model.vertices[static_cast<size_t>(face[0])];
    const Eigen::Vector3d normal =
        (model.vertices[static_cast<size_t>(face[1])] - wa).cross(model.vertices[static_cast<size_t>(face[2])] - wa);
    const double shade = 0.35 + 0.65 * std::abs(normal.normalized().dot(forward));
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(size_px - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(draw - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        // Barycentric weights of b and c.
        const double wb = ((px - a.x()) * (c.y() - a.y()) - (c.x() - a.x()) * (py - a.y())) / area;
        const double wc = ((b.x() - a.x()) * (py - a.y()) - (px - a.x()) * (b.y() - a.y())) / area;
        const double wa_ = 1 - wb - wc;
        if (wb < 0 || wc < 0 || wa_ < 0) continue;
        const double z = wa_ * a.z() + wb * b.z() + wc * c.z();
        double& nearest = depth.at<double>(y, x);
        if (z >= nearest) continue;
        nearest = z;
        cv::Vec3b& pixel = image.at<cv::Vec3b>(y, x);
        for (int k = 0; k < 3; ++k) {
          const double colour = wa_ * map.vertex_colour[static_cast<size_t>(face[0])][static_cast<size_t>(k)] +
                                wb * map.vertex_colour[static_cast<size_t>(face[1])][static_cast<size_t>(k)] +
                                wc * map.vertex_colour[static_cast<size_t>(face[2])][static_cast<size_t>(k)];
          pixel[2 - k] = cv::saturate_cast<uint8_t>(shade * colour);  // RGB -> BGR
        }
      }
    }
  }
  // The colour bar: 0 at the left, the full scale at the right.
  const int bar_x0 = size_px / 10, bar_x1 = size_px - size_px / 10;
  const int bar_y0 = draw + bar_height / 6, bar_y1 = draw + bar_height / 2;
  for (int x = bar_x0; x < bar_x1; ++x) {
    const std::array<uint8_t, 3> colour =
        ErrorColour(map.full_scale_mm * (x - bar_x0) / std::max(1, bar_x1 - bar_x0 - 1), map.full_scale_mm);
    cv::line(image, cv::Point(x, bar_y0), cv::Point(x, bar_y1), cv::Scalar(colour[2], colour[1], colour[0]));
  }
  const double font = std::max(0.3, bar_height / 60.0);
  char label[64];
  std::snprintf(label, sizeof(label), ">= %.3g mm", map.full_scale_mm);
  cv::putText(image, "0 mm", cv::Point(bar_x0, size_px - 3), cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0));
  cv::putText(image, label, cv::Point(bar_x1 - static_cast<int>(5 * bar_height * font), size_px - 3),
              cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(0, 0, 0));
  return image;
}

std::vector<std::string> WriteErrorPictures(const std::string& prefix, const TriangleMesh& model,
                                            const ErrorMap& map, const Eigen::Vector3d& up,
                                            const ErrorMapOptions& options) {
  ThrowIfInvalid(options, "ErrorMapOptions");
  const Eigen::Vector3d axis = up.normalized();
  // A horizontal direction: the unit axis least aligned with up, made orthogonal to it.
  Eigen::Index least = 0;
  axis.cwiseAbs().minCoeff(&least);
  const Eigen::Vector3d first = (Eigen::Vector3d::Unit(least) - axis[least] * axis).normalized();
  std::vector<std::string> written;
  WriteErrorMapPly(prefix + ".ply", model, map);
  written.push_back(prefix + ".ply");
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d direction = Eigen::AngleAxisd(k * 3.14159265358979323846 / 2, axis) * first;
    const std::string path = prefix + "_view" + std::to_string(k) + ".png";
    WritePng(path, RenderErrorView(model, map, direction, axis, options.view_size_px));
    written.push_back(path);
  }
  const Eigen::Vector3d top_up = first;
  const std::string top = prefix + "_top.png";
  WritePng(top, RenderErrorView(model, map, -axis, top_up, options.view_size_px));
  written.push_back(top);
  return written;
}

}  // namespace stria
