#include "pipeline/previews.h"

#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/image_io.h"

namespace stria {

void WriteFalseColourPng(const std::string& path, const cv::Mat& map, double low, double high,
                         bool zero_is_invalid) {
  STRIA_CHECK_EQ(map.type(), CV_32FC1);
  cv::Mat valid(map.size(), CV_8UC1);
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (int y = 0; y < map.rows; ++y) {
    for (int x = 0; x < map.cols; ++x) {
      const float value = map.at<float>(y, x);
      const bool ok = std::isfinite(value) && !(zero_is_invalid && value == 0.0f);
      valid.at<uint8_t>(y, x) = ok ? 255 : 0;
      if (!ok) continue;
      lo = std::min(lo, static_cast<double>(value));
      hi = std::max(hi, static_cast<double>(value));
    }
  }
  if (low < high) {
    lo = low;
    hi = high;
  }
  if (!(lo < hi)) {
    lo = 0;
    hi = 1;
  }
  cv::Mat scaled(map.size(), CV_8UC1, cv::Scalar(0));
  for (int y = 0; y < map.rows; ++y) {
    for (int x = 0; x < map.cols; ++x) {
      if (valid.at<uint8_t>(y, x) == 0) continue;
      const double t = (static_cast<double>(map.at<float>(y, x)) - lo) / (hi - lo);
      scaled.at<uint8_t>(y, x) = static_cast<uint8_t>(std::lround(255.0 * std::clamp(t, 0.0, 1.0)));
    }
  }
  cv::Mat colour;
  cv::applyColorMap(scaled, colour, cv::COLORMAP_TURBO);
  colour.setTo(cv::Scalar::all(0), valid == 0);
  WritePng(path, colour);
}

}  // namespace stria
