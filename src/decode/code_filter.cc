#include "decode/code_filter.h"

#include <cmath>
#include <limits>
#include <vector>

#include "util/error.h"
#include "util/options.h"

namespace stria {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// What the neighbours on one side predict for the pixel: NaN unless both are valid.
float SidePrediction(float n1, float n2) {
  if (!std::isfinite(n1) || !std::isfinite(n2)) return kNaN;
  return 2.0f * n1 - n2;
}

// True when, along the axis (dx, dy), both sides predict a value and neither prediction is within `tolerance`.
bool Disagrees(const cv::Mat& map, int x, int y, int dx, int dy, float tolerance) {
  const float c = map.at<float>(y, x);
  const auto at = [&](int k) {
    const int xx = x + k * dx;
    const int yy = y + k * dy;
    if (xx < 0 || yy < 0 || xx >= map.cols || yy >= map.rows) return kNaN;
    return map.at<float>(yy, xx);
  };
  const float before = SidePrediction(at(-1), at(-2));
  const float after = SidePrediction(at(1), at(2));
  if (!std::isfinite(before) || !std::isfinite(after)) return false;
  return std::abs(c - before) > tolerance && std::abs(c - after) > tolerance;
}

void MarkDisagreeing(const cv::Mat& map, float tolerance, const cv::Mat& label, std::vector<uint8_t>* reject) {
  for (int y = 0; y < map.rows; ++y) {
    const uint8_t* l = label.ptr<uint8_t>(y);
    for (int x = 0; x < map.cols; ++x) {
      if (l[x] != static_cast<uint8_t>(CodeLabel::kValid)) continue;
      if (Disagrees(map, x, y, 1, 0, tolerance) || Disagrees(map, x, y, 0, 1, tolerance)) {
        (*reject)[static_cast<size_t>(y) * static_cast<size_t>(map.cols) + static_cast<size_t>(x)] = 1;
      }
    }
  }
}

}  // namespace

std::string CodeFilterOptions::Check() const {
  STRIA_CHECK_OPTION_GT(max_deviation_px, 0.0);
  return {};
}

int FilterInconsistentCodes(const CodeFilterOptions& options, CodeMap* codes) {
  ThrowIfInvalid(options, "CodeFilterOptions");
  STRIA_CHECK(codes != nullptr);
  STRIA_CHECK(!codes->label.empty());
  const float tolerance = static_cast<float>(options.max_deviation_px);
  std::vector<uint8_t> reject(codes->label.total(), 0);
  if (codes->HasU()) MarkDisagreeing(codes->u, tolerance, codes->label, &reject);
  if (codes->HasV()) MarkDisagreeing(codes->v, tolerance, codes->label, &reject);
  int removed = 0;
  for (int y = 0; y < codes->label.rows; ++y) {
    for (int x = 0; x < codes->label.cols; ++x) {
      if (reject[static_cast<size_t>(y) * static_cast<size_t>(codes->label.cols) + static_cast<size_t>(x)] == 0) {
        continue;
      }
      ++removed;
      codes->label.at<uint8_t>(y, x) = static_cast<uint8_t>(CodeLabel::kInconsistent);
      if (codes->HasU()) codes->u.at<float>(y, x) = kNaN;
      if (codes->HasV()) codes->v.at<float>(y, x) = kNaN;
      if (!codes->confidence.empty()) codes->confidence.at<float>(y, x) = 0.0f;
    }
  }
  return removed;
}

}  // namespace stria
