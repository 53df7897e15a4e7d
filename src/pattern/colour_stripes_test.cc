#include "pattern/colour_stripes.h"

#include <cstdio>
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

// Without spacing the boundaries are the transitions; with spacing every non-black stripe has a left and a right
// edge against black, at the columns where the rendered image changes, and a longer unique window.
TEST(ColourStripesTest, SpacedLayoutHasTwoBoundariesPerStripe) {
  ColourStripeOptions options;
  options.projector_width = 1024;
  options.projector_height = 3;
  const ColourStripeLayout plain = MakeColourStripeLayout(options);
  ASSERT_EQ(plain.NumBoundaries(), plain.NumTransitions());
  for (int j = 0; j < plain.NumTransitions(); ++j) {
    int signs[3];
    TransitionSigns(plain, j, signs);
    EXPECT_DOUBLE_EQ(plain.boundaries[static_cast<size_t>(j)].column, plain.TransitionColumn(j));
    for (int c = 0; c < 3; ++c) EXPECT_EQ(plain.boundaries[static_cast<size_t>(j)].signs[c], signs[c]);
  }
  EXPECT_EQ(plain.BoundaryPitch(), 8);
  EXPECT_LE(plain.unique_window, options.n);

  options.stripe_width_px = 5;
  options.spacing_px = 3;
  const ColourStripeLayout spaced = MakeColourStripeLayout(options);
  EXPECT_EQ(spaced.colours.size(), 128u);  // 128 * 8 - 3 = 1021 columns: all fit
  EXPECT_EQ(spaced.first_column, 1);       // centred
  EXPECT_EQ(spaced.BoundaryPitch(), 3);
  int non_black = 0;
  for (const int colour : spaced.colours) non_black += colour != 0;
  ASSERT_EQ(spaced.NumBoundaries(), 2 * non_black);
  // The rendered row changes exactly at the boundaries (between columns column - 0.5 and column + 0.5), with the
  // boundaries' signs, and nowhere else.
  const cv::Mat image = RenderColourStripeFrame(options, 0);
  std::map<int, const ColourStripeBoundary*> at;  // left pixel of the change -> boundary
  for (const ColourStripeBoundary& b : spaced.boundaries) at[static_cast<int>(b.column - 0.5)] = &b;
  int changes = 0;
  for (int x = 0; x + 1 < image.cols; ++x) {
    const cv::Vec3b a = image.at<cv::Vec3b>(1, x), b = image.at<cv::Vec3b>(1, x + 1);
    if (a == b) continue;
    ++changes;
    ASSERT_TRUE(at.count(x)) << "change between columns " << x << " and " << x + 1;
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(at[x]->signs[c], (b[2 - c] > a[2 - c]) - (b[2 - c] < a[2 - c])) << x << " channel " << c;
    }
  }
  EXPECT_EQ(changes, spaced.NumBoundaries());
  // unique_window is the shortest length whose windows of boundary signs are all unique.
  const auto unique = [&](int length) {
    std::set<std::vector<int>> windows;
    for (int b = 0; b + length <= spaced.NumBoundaries(); ++b) {
      std::vector<int> window;
      for (int i = b; i < b + length; ++i) {
        const int* s = spaced.boundaries[static_cast<size_t>(i)].signs;
        window.push_back(s[0] + 3 * s[1] + 9 * s[2]);
      }
      if (!windows.insert(window).second) return false;
    }
    return true;
  };
  ASSERT_GT(spaced.unique_window, 1);
  EXPECT_TRUE(unique(spaced.unique_window));
  EXPECT_FALSE(unique(spaced.unique_window - 1));
  std::printf("spaced 5+3 px: %d boundaries, unique window %d (unspaced: %d)\n", spaced.NumBoundaries(),
              spaced.unique_window, plain.unique_window);

  // The spec carries spacing_px (only when non-zero, so unspaced specs stay as before).
  EXPECT_EQ(ToSpec(ColourStripeOptions{}).params.count("spacing_px"), 0u);
  const PatternSequenceSpec spec = ToSpec(options);
  EXPECT_EQ(spec.params.at("spacing_px"), "3");
  EXPECT_EQ(ColourStripeOptionsFromSpec(spec).spacing_px, 3);
  EXPECT_EQ(cv::norm(RenderPattern(spec, 0), image, cv::NORM_INF), 0);
  options.spacing_px = -1;
  EXPECT_THAT(options.Check(), HasSubstr("spacing_px"));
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
