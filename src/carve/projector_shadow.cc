#include "carve/projector_shadow.h"

#include <cmath>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

// Per pixel, the largest channel, as float.
cv::Mat MaxChannel(const cv::Mat& image) {
  cv::Mat value;
  image.convertTo(value, CV_32F);
  if (value.channels() == 1) return value;
  std::vector<cv::Mat> channels;
  cv::split(value, channels);
  cv::Mat largest = channels[0];
  for (size_t c = 1; c < channels.size(); ++c) largest = cv::max(largest, channels[c]);
  return largest;
}

}  // namespace

std::string ProjectorShadowOptions::Check() const {
  STRIA_CHECK_OPTION_GT(max_contrast, 0.0);
  STRIA_CHECK_OPTION_LT(max_contrast, 1.0);
  STRIA_CHECK_OPTION_GT(max_white, 0.0);
  STRIA_CHECK_OPTION_LE(max_white, 1.0);
  STRIA_CHECK_OPTION_GE(erode_px, 0);
  return "";
}

cv::Mat ProjectorShadowMask(const cv::Mat& white, const cv::Mat& black, const cv::Mat& depth,
                            const ProjectorShadowOptions& options, const std::string& where) {
  ThrowIfInvalid(options, "ProjectorShadowOptions");
  if (white.empty() || (white.depth() != CV_8U && white.depth() != CV_16U)) {
    ThrowInputError(where, "has no 8 or 16 bit all-white frame", "Record the sequence with its white frame");
  }
  if (!black.empty() && (black.type() != white.type() || black.size() != white.size())) {
    ThrowInputError(where, "its black frame differs in size or type from its white frame",
                    "Record the whole sequence with one camera setting");
  }
  if (depth.type() != CV_32FC1 || depth.size() != white.size()) {
    ThrowInputError(where, "its depth map is not a float image of the frames' size",
                    "Reconstruct the view with the session's calibration");
  }
  const double full_scale = white.depth() == CV_8U ? 255.0 : 65535.0;
  const cv::Mat white_value = MaxChannel(white);
  cv::Mat contrast = white_value.clone();
  if (!black.empty()) contrast -= MaxChannel(black);
  cv::Mat dark = (contrast < options.max_contrast * full_scale) & (white_value < options.max_white * full_scale);
  // A decoded pixel (finite depth) is lit.
  cv::Mat decoded = depth == depth;  // false for NaN
  dark.setTo(0, decoded);
  if (options.erode_px > 0) {
    const int size = 2 * options.erode_px + 1;
    cv::erode(dark, dark, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(size, size)), cv::Point(-1, -1), 1,
              cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  return dark;
}

}  // namespace stria
