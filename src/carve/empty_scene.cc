#include "carve/empty_scene.h"

#include <cmath>

#include <opencv2/core.hpp>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

// Per pixel, the largest absolute difference over the channels, as float.
cv::Mat MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  diff.convertTo(diff, CV_32F);
  if (diff.channels() == 1) return diff;
  std::vector<cv::Mat> channels;
  cv::split(diff, channels);
  cv::Mat largest = channels[0];
  for (size_t c = 1; c < channels.size(); ++c) largest = cv::max(largest, channels[c]);
  return largest;
}

// Per pixel, the least channel (the lit test must hold in every channel).
cv::Mat MinChannel(const cv::Mat& image) {
  cv::Mat value;
  image.convertTo(value, CV_32F);
  if (value.channels() == 1) return value;
  std::vector<cv::Mat> channels;
  cv::split(value, channels);
  cv::Mat least = channels[0];
  for (size_t c = 1; c < channels.size(); ++c) least = cv::min(least, channels[c]);
  return least;
}

}  // namespace

std::string EmptySceneOptions::Check() const {
  STRIA_CHECK_OPTION_GT(noise_sigma, 0.0);
  STRIA_CHECK_OPTION_GT(match_sigmas, 0.0);
  STRIA_CHECK_OPTION_GT(min_contrast, 0.0);
  STRIA_CHECK_OPTION_LT(min_contrast, 1.0);
  return "";
}

cv::Mat EmptySceneBackground(const std::vector<cv::Mat>& view_frames, const std::vector<cv::Mat>& empty_frames,
                             int white, int black, const EmptySceneOptions& options, const std::string& where) {
  ThrowIfInvalid(options, "EmptySceneOptions");
  const int patterns = static_cast<int>(empty_frames.size());
  if (white < 0 || white >= patterns || empty_frames[static_cast<size_t>(white)].empty()) {
    ThrowInputError(where, "the empty-scene capture has no all-white frame",
                    "Capture the empty scene at least under the white pattern");
  }
  const cv::Mat& reference = empty_frames[static_cast<size_t>(white)];
  const int type = reference.type();
  if (reference.depth() != CV_8U && reference.depth() != CV_16U) {
    ThrowInputError(where, "the empty-scene frames are not 8 or 16 bit images", "Capture them like the views");
  }
  const double full_scale = reference.depth() == CV_8U ? 255.0 : 65535.0;
  for (int i = 0; i < patterns; ++i) {
    const cv::Mat& empty = empty_frames[static_cast<size_t>(i)];
    if (empty.empty()) continue;
    if (i >= static_cast<int>(view_frames.size()) || view_frames[static_cast<size_t>(i)].empty()) {
      ThrowInputError(where, "the view has no frame of pattern " + std::to_string(i) + ", which the empty scene has",
                      "Record the view's whole sequence");
    }
    const cv::Mat& frame = view_frames[static_cast<size_t>(i)];
    if (empty.type() != type || frame.type() != type || empty.size() != reference.size() ||
        frame.size() != reference.size()) {
      ThrowInputError(where,
                      "the frames of pattern " + std::to_string(i) +
                          " differ in size or type between the view and the empty scene",
                      "Capture the empty scene with the camera settings of the views");
    }
  }
  // Lit in the empty scene: the comparison can tell the background from an object there.
  cv::Mat lit_value = MinChannel(reference);
  const bool has_black = black >= 0 && black < patterns && !empty_frames[static_cast<size_t>(black)].empty();
  if (has_black) lit_value -= MinChannel(empty_frames[static_cast<size_t>(black)]);
  cv::Mat background = lit_value >= options.min_contrast * full_scale;
  const double tolerance = options.match_sigmas * std::sqrt(2.0) * options.noise_sigma * full_scale;
  for (int i = 0; i < patterns; ++i) {
    const cv::Mat& empty = empty_frames[static_cast<size_t>(i)];
    if (empty.empty()) continue;
    const cv::Mat match = MaxAbsDiff(view_frames[static_cast<size_t>(i)], empty) <= tolerance;
    background &= match;
  }
  return background;
}

}  // namespace stria
