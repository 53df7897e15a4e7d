#include "decode/code_filter.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "util/error.h"

namespace stria {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// A map of `width` x `height`, all valid, u(x, y) given by `f`, columns only.
template <typename F>
CodeMap MakeMap(int width, int height, F f) {
  CodeMap codes;
  codes.u.create(height, width, CV_32FC1);
  codes.confidence.create(height, width, CV_32FC1);
  codes.label.create(height, width, CV_8UC1);
  codes.label.setTo(static_cast<int>(CodeLabel::kValid));
  codes.confidence.setTo(1.0);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) codes.u.at<float>(y, x) = f(x, y);
  }
  return codes;
}

bool Valid(const CodeMap& codes, int x, int y) {
  return codes.label.at<uint8_t>(y, x) == static_cast<uint8_t>(CodeLabel::kValid);
}

TEST(CodeFilterTest, KeepsSteepSmoothSurfacesAndBothSidesOfAStep) {
  // A ramp of 6 projector px per camera px, curving gently, with a 150 px step at x = 20.
  CodeMap codes = MakeMap(40, 10, [](int x, int y) {
    return static_cast<float>(6.0 * x + 0.01 * x * x + 0.5 * y + (x >= 20 ? 150.0 : 0.0));
  });
  EXPECT_EQ(FilterInconsistentCodes({}, &codes), 0);
  EXPECT_TRUE(Valid(codes, 19, 5));
  EXPECT_TRUE(Valid(codes, 20, 5));
}

TEST(CodeFilterTest, RemovesAMixedLineBetweenTwoSurfacesAndIsolatedSpikes) {
  // Left surface u = 100 + 0.8 x, right surface u = 400 + 0.8 x; column 10 holds garbage of a mixed pixel.
  CodeMap codes = MakeMap(21, 12, [](int x, int y) {
    if (x == 10) return static_cast<float>(250 + 3 * (y % 2));
    return static_cast<float>((x < 10 ? 100.0 : 400.0) + 0.8 * x + 0.1 * y);
  });
  codes.u.at<float>(6, 4) += 37.0f;  // an isolated spike inside the left surface
  const int removed = FilterInconsistentCodes({}, &codes);
  EXPECT_EQ(removed, 12 + 1);
  for (int y = 0; y < 12; ++y) {
    EXPECT_FALSE(Valid(codes, 10, y)) << y;
    EXPECT_EQ(codes.label.at<uint8_t>(y, 10), static_cast<uint8_t>(CodeLabel::kInconsistent));
    EXPECT_TRUE(std::isnan(codes.u.at<float>(y, 10)));
    EXPECT_EQ(codes.confidence.at<float>(y, 10), 0.0f);
    EXPECT_TRUE(Valid(codes, 9, y)) << y;
    EXPECT_TRUE(Valid(codes, 11, y)) << y;
  }
  EXPECT_FALSE(Valid(codes, 4, 6));
  EXPECT_TRUE(Valid(codes, 3, 6));
  EXPECT_TRUE(Valid(codes, 5, 6));
}

TEST(CodeFilterTest, JudgesEachAxisAndSkipsInvalidNeighbours) {
  // Rows code v; a pixel next to an undecoded hole agrees with its remaining side.
  CodeMap codes = MakeMap(8, 8, [](int, int y) { return static_cast<float>(2.0 * y); });
  codes.v = codes.u.clone();
  codes.u.setTo(1.0);  // constant u: never a reason to remove
  codes.label.at<uint8_t>(3, 4) = static_cast<uint8_t>(CodeLabel::kLowContrast);
  codes.u.at<float>(3, 4) = kNaN;
  codes.v.at<float>(3, 4) = kNaN;
  codes.v.at<float>(5, 5) = 60.0f;  // a spike in v only
  EXPECT_EQ(FilterInconsistentCodes({}, &codes), 1);
  EXPECT_FALSE(Valid(codes, 5, 5));
  EXPECT_TRUE(Valid(codes, 4, 2));
  EXPECT_TRUE(Valid(codes, 4, 4));
}

TEST(CodeFilterTest, OptionsAreChecked) {
  CodeMap codes = MakeMap(4, 4, [](int x, int) { return static_cast<float>(x); });
  CodeFilterOptions options;
  options.max_deviation_px = 0;
  EXPECT_THROW(FilterInconsistentCodes(options, &codes), InputError);
}

}  // namespace
}  // namespace stria
