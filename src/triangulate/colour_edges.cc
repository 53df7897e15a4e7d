#include "triangulate/colour_edges.h"

#include <cmath>
#include <limits>

#include <omp.h>

#include "util/error.h"
#include "util/options.h"

namespace stria {

DepthResult TriangulateColourEdges(const RigCalibration& calibration, const ColourStripeDecodeResult& decoded,
                                   const TriangulateOptions& options) {
  ThrowIfInvalid(options, "TriangulateOptions");
  const cv::Size size = decoded.codes.u.size();
  const LensModel& camera = calibration.camera;
  if (camera.width != size.width || camera.height != size.height) {
    ThrowInputError("calibration",
                    "its camera is " + std::to_string(camera.width) + "x" + std::to_string(camera.height) +
                        " but the decoded image is " + std::to_string(size.width) + "x" +
                        std::to_string(size.height),
                    "Use the calibration of the camera that recorded the session");
  }
  const PointTriangulator triangulator(calibration, options);
  const size_t count = decoded.edges.size();
  std::vector<TriangulatedPoint> points(count);
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
#pragma omp parallel for num_threads(threads) schedule(dynamic, 256)
  for (size_t k = 0; k < count; ++k) {
    const ColourEdge& edge = decoded.edges[k];
    if (edge.transition < 0 || static_cast<double>(edge.confidence) < options.min_confidence) continue;
    Eigen::Vector3d ray;
    if (!camera.Unproject(Eigen::Vector2d(edge.x, edge.row), &ray)) continue;
    points[k] = triangulator.ColumnPlane(ray / ray.z(), static_cast<double>(edge.u));
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  DepthResult result;
  result.depth.create(size, CV_32FC1);
  result.depth.setTo(nan);
  result.points.create(size, CV_32FC3);
  result.points.setTo(cv::Scalar::all(nan));
  result.gap.create(size, CV_32FC1);
  result.gap.setTo(nan);
  result.confidence = cv::Mat::zeros(size, CV_32FC1);
  for (size_t k = 0; k < count; ++k) {
    if (!points[k].valid()) continue;
    const ColourEdge& edge = decoded.edges[k];
    const int x = static_cast<int>(std::lround(edge.x));
    if (x < 0 || x >= size.width) continue;
    float& confidence = result.confidence.at<float>(edge.row, x);
    if (!(edge.confidence > confidence)) continue;
    if (confidence == 0) ++result.num_points;
    confidence = edge.confidence;
    const Eigen::Vector3d& p = points[k].point;
    result.points.at<cv::Vec3f>(edge.row, x) =
        cv::Vec3f(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
    result.depth.at<float>(edge.row, x) = static_cast<float>(p.z());
    result.gap.at<float>(edge.row, x) = 0.0f;
  }
  return result;
}

}  // namespace stria
