#include "pattern/colour_stripes.h"

#include <map>
#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "util/error.h"

namespace stria {
namespace {

using testing::HasSubstr;

// Every window of n symbols of the cyclic sequence occurs exactly once: the de Bruijn property.
void ExpectDeBruijn(int k, int n) {
  const std::vector<int> sequence = DeBruijnSequence(k, n);
  int expected = 1;
  for (int i = 0; i < n; ++i) expected *= k;
  ASSERT_EQ(static_cast<int>(sequence.size()), expected) << "k " << k << " n " << n;
  std::set<std::vector<int>> windows;
  for (size_t i = 0; i < sequence.size(); ++i) {
    std::vector<int> window;
    for (int j = 0; j < n; ++j) window.push_back(sequence[(i + static_cast<size_t>(j)) % sequence.size()]);
    for (const int symbol : window) ASSERT_TRUE(symbol >= 0 && symbol < k);
    EXPECT_TRUE(windows.insert(window).second) << "repeated window at " << i << " (k " << k << " n " << n << ")";
  }
}

TEST(ColourStripesTest, DeBruijnProperty) {
  for (const auto& [k, n] : std::vector<std::pair<int, int>>{{5, 3}, {2, 1}, {2, 5}, {3, 4}, {7, 2}, {4, 3}}) {
    ExpectDeBruijn(k, n);
  }
}

TEST(ColourStripesTest, DefaultLayoutFillsTheProjectorWithUniqueWindows) {
  const ColourStripeOptions options;  // k 5, n 3, 8 px, 1024 wide
  const ColourStripeLayout layout = MakeColourStripeLayout(options);
  ASSERT_EQ(layout.NumTransitions(), 127);  // 125 + n - 1
  ASSERT_EQ(layout.colours.size(), 128u);
  EXPECT_EQ(layout.first_column, 0);
  // Linear windows of 3 transitions are unique; consecutive colours differ by the transition.
  std::set<std::vector<int>> windows;
  for (int j = 0; j + 3 <= layout.NumTransitions(); ++j) {
    EXPECT_TRUE(windows.insert({layout.transitions[j], layout.transitions[j + 1], layout.transitions[j + 2]}).second);
  }
  EXPECT_EQ(windows.size(), 125u);
  for (int j = 0; j < layout.NumTransitions(); ++j) {
    EXPECT_GE(layout.transitions[j], 1);
    EXPECT_LE(layout.transitions[j], 5);
    EXPECT_EQ(layout.colours[j] ^ layout.colours[j + 1], layout.transitions[j]);
    int signs[3];
    TransitionSigns(layout, j, signs);
    int changed = 0;
    for (int c = 0; c < 3; ++c) changed |= (signs[c] != 0) << c;
    EXPECT_EQ(changed, layout.transitions[j]);
  }
}

TEST(ColourStripesTest, RenderedImageMatchesLayout) {
  ColourStripeOptions options;
  options.projector_width = 1100;  // wider than the 1024 px sequence: centred, black margins
  options.projector_height = 7;
  const ColourStripeLayout layout = MakeColourStripeLayout(options);
  EXPECT_EQ(layout.first_column, 38);
  const cv::Mat image = RenderColourStripeFrame(options, 0);
  ASSERT_EQ(image.type(), CV_8UC3);
  ASSERT_EQ(image.cols, 1100);
  ASSERT_EQ(image.rows, 7);
  for (int x = 0; x < image.cols; ++x) {
    const int s = x - layout.first_column;
    int colour = 0;
    if (s >= 0 && s / 8 < 128) colour = layout.colours[static_cast<size_t>(s / 8)];
    const cv::Vec3b expected((colour & 4) ? 255 : 0, (colour & 2) ? 255 : 0, (colour & 1) ? 255 : 0);
    for (int y = 0; y < image.rows; ++y) ASSERT_EQ(image.at<cv::Vec3b>(y, x), expected) << x << "," << y;
  }
  // Transition 0 lies between the first two stripes, at the boundary of columns 45 and 46.
  EXPECT_DOUBLE_EQ(layout.TransitionColumn(0), 38 + 8 - 0.5);

  // A narrower projector cuts the sequence on the right.
  options.projector_width = 300;
  options.stripe_width_px = 7;
  const ColourStripeLayout narrow = MakeColourStripeLayout(options);
  EXPECT_EQ(narrow.first_column, 0);
  EXPECT_EQ(narrow.colours.size(), 43u);  // ceil(300 / 7)
}

TEST(ColourStripesTest, SpecRoundTripAndCalibrationFrames) {
  ColourStripeOptions options;
  options.k = 4;
  options.n = 4;
  options.stripe_width_px = 3;
  options.calibration_frames = true;
  const PatternSequenceSpec spec = ToSpec(options);
  EXPECT_EQ(spec.family, "colour-stripes");
  ASSERT_EQ(NumPatterns(spec), 6);
  const char* names[] = {"stripes", "white", "black", "red", "green", "blue"};
  const cv::Vec3b colours[] = {{0, 0, 0}, {255, 255, 255}, {0, 0, 0}, {0, 0, 255}, {0, 255, 0}, {255, 0, 0}};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(PatternName(spec, i), names[i]);
    const cv::Mat image = RenderPattern(spec, i);
    ASSERT_EQ(image.type(), CV_8UC3);
    if (i > 0) {
      EXPECT_EQ(image.at<cv::Vec3b>(3, 5), colours[i]) << names[i];
    }
  }
  EXPECT_EQ(cv::norm(RenderPattern(spec, 0), RenderColourStripeFrame(options, 0), cv::NORM_INF), 0);
  const ColourStripeOptions back = ColourStripeOptionsFromSpec(spec);
  EXPECT_EQ(back.k, 4);
  EXPECT_EQ(back.n, 4);
  EXPECT_EQ(back.stripe_width_px, 3);
  EXPECT_TRUE(back.calibration_frames);
  EXPECT_EQ(NumPatterns(ToSpec(ColourStripeOptions{})), 1);  // one frame by default
}

TEST(ColourStripesTest, BadSpecsNameTheParameter) {
  PatternSequenceSpec spec = ToSpec(ColourStripeOptions{});
  spec.params["k"] = "9";
  try {
    NumPatterns(spec);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("colour-stripes pattern sequence: k = 9; must be <= 7"));
  }
  spec.params["k"] = "five";
  try {
    NumPatterns(spec);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("parameter 'k' = 'five' is not an integer"));
  }
  spec = ToSpec(ColourStripeOptions{});
  spec.params.erase("projector_width");
  try {
    NumPatterns(spec);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("parameter 'projector_width' is missing"));
  }
  spec = ToSpec(ColourStripeOptions{});
  try {
    RenderPattern(spec, 1);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("pattern 1 does not exist; the sequence has 1 patterns"));
  }
}

}  // namespace
}  // namespace stria
