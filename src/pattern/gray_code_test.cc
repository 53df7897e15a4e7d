#include "pattern/gray_code.h"

#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/structured_light.hpp>

#include "pattern/pattern_sequence.h"
#include "util/error.h"

namespace stria {
namespace {

using testing::HasSubstr;

TEST(GrayCodeTest, BitsAndCodes) {
  EXPECT_EQ(GrayBitsFor(1024), 10);
  EXPECT_EQ(GrayBitsFor(768), 10);
  EXPECT_EQ(GrayBitsFor(1025), 11);
  EXPECT_EQ(GrayBitsFor(912), 10);
  EXPECT_EQ(GrayBitsFor(1140), 11);
  EXPECT_EQ(GrayBitsFor(2), 1);
  for (unsigned x = 0; x < 5000; ++x) {
    EXPECT_EQ(GrayDecode(GrayEncode(x)), x);
    // Neighbouring codes differ in exactly one bit: the property the sub-pixel decoder relies on.
    EXPECT_EQ(__builtin_popcount(GrayEncode(x) ^ GrayEncode(x + 1)), 1);
  }
}

TEST(GrayCodeTest, DefaultOrderIsWhiteBlackThenColumnsThenRowsMsbFirst) {
  GrayCodeOptions options;  // 1024 x 768
  const std::vector<GrayFrame> frames = GrayCodeFrames(options);
  ASSERT_EQ(frames.size(), 42u);
  EXPECT_EQ(GrayFrameName(frames[0]), "white");
  EXPECT_EQ(GrayFrameName(frames[1]), "black");
  EXPECT_EQ(GrayFrameName(frames[2]), "col_b9");
  EXPECT_EQ(GrayFrameName(frames[3]), "col_b9_inv");
  EXPECT_EQ(GrayFrameName(frames[21]), "col_b0_inv");
  EXPECT_EQ(GrayFrameName(frames[22]), "row_b9");
  EXPECT_EQ(GrayFrameName(frames[41]), "row_b0_inv");
}

TEST(GrayCodeTest, OptionsShapeTheSequence) {
  GrayCodeOptions options;
  options.projector_width = 1920;
  options.projector_height = 1080;
  options.rows = false;
  options.msb_first = false;
  options.lowest_bit = 2;
  options.white_black = GrayCodeOptions::WhiteBlack::kLast;
  const std::vector<GrayFrame> frames = GrayCodeFrames(options);
  ASSERT_EQ(frames.size(), 2u * 9u + 2u);  // bits 2..10 of 11
  EXPECT_EQ(GrayFrameName(frames[0]), "col_b2");
  EXPECT_EQ(GrayFrameName(frames[17]), "col_b10_inv");
  EXPECT_EQ(GrayFrameName(frames[18]), "white");

  options.inverses = false;
  EXPECT_EQ(GrayCodeFrames(options).size(), 9u + 2u);
  options.white_black = GrayCodeOptions::WhiteBlack::kNone;
  EXPECT_THAT(options.Check(), HasSubstr("without inverses"));
}

TEST(GrayCodeTest, RenderedStripesCarryTheGrayCode) {
  GrayCodeOptions options;
  options.projector_width = 912;
  options.projector_height = 1140;
  for (const GrayFrame& frame : GrayCodeFrames(options)) {
    const cv::Mat image = RenderGrayFrame(options, frame);
    ASSERT_EQ(image.cols, 912);
    ASSERT_EQ(image.rows, 1140);
    for (int y = 0; y < image.rows; y += 37) {
      for (int x = 0; x < image.cols; x += 13) {
        uint8_t expected = 255;
        if (frame.kind == GrayFrame::Kind::kBlack) expected = 0;
        if (frame.kind == GrayFrame::Kind::kBit) {
          const unsigned coordinate = static_cast<unsigned>(frame.axis == GrayAxis::kColumns ? x : y);
          const bool lit = ((GrayEncode(coordinate) >> frame.bit) & 1u) != 0;
          expected = lit != frame.inverse ? 255 : 0;
        }
        ASSERT_EQ(image.at<uint8_t>(y, x), expected) << GrayFrameName(frame) << " at " << x << "," << y;
      }
    }
  }
}

// OpenCV's GrayCodePattern is the order third-party captures arrive in; ours must reproduce it pixel for pixel.
TEST(GrayCodeTest, OpenCvOrderMatchesOpenCvGrayCodePatternPixelForPixel) {
  for (const cv::Size size : {cv::Size(1024, 768), cv::Size(800, 600), cv::Size(1280, 800)}) {
    cv::structured_light::GrayCodePattern::Params params;
    params.width = size.width;
    params.height = size.height;
    const cv::Ptr<cv::structured_light::GrayCodePattern> opencv =
        cv::structured_light::GrayCodePattern::create(params);
    std::vector<cv::Mat> reference;
    ASSERT_TRUE(opencv->generate(reference));
    cv::Mat white;
    cv::Mat black;
    opencv->getImagesForShadowMasks(black, white);
    reference.push_back(white);
    reference.push_back(black);

    const GrayCodeOptions options = OpenCvGrayCodeOrder(size.width, size.height);
    const std::vector<GrayFrame> frames = GrayCodeFrames(options);
    ASSERT_EQ(frames.size(), reference.size());
    for (size_t i = 0; i < frames.size(); ++i) {
      const cv::Mat ours = RenderGrayFrame(options, frames[i]);
      EXPECT_EQ(cv::norm(ours, reference[i], cv::NORM_INF), 0.0) << size << " pattern " << i;
    }
  }
}

TEST(GrayCodeTest, SpecRoundTripsAndDrivesPatternSequence) {
  GrayCodeOptions options;
  options.projector_width = 1280;
  options.projector_height = 800;
  options.lowest_bit = 1;
  options.columns_first = false;
  const PatternSequenceSpec spec = ToSpec(options);
  EXPECT_EQ(spec.family, "gray");
  const GrayCodeOptions back = GrayCodeOptionsFromSpec(spec);
  EXPECT_EQ(back.projector_width, 1280);
  EXPECT_EQ(back.lowest_bit, 1);
  EXPECT_FALSE(back.columns_first);
  const std::vector<GrayFrame> frames = GrayCodeFrames(options);
  ASSERT_EQ(NumPatterns(spec), static_cast<int>(frames.size()));
  std::set<std::string> names;
  for (int i = 0; i < NumPatterns(spec); ++i) {
    names.insert(PatternName(spec, i));
    EXPECT_EQ(cv::norm(RenderPattern(spec, i), RenderGrayFrame(options, frames[static_cast<size_t>(i)]),
                       cv::NORM_INF),
              0.0);
  }
  EXPECT_EQ(names.size(), frames.size()) << "pattern names must be unique";
}

TEST(GrayCodeTest, MalformedSpecsNameTheParameter) {
  PatternSequenceSpec spec = ToSpec(GrayCodeOptions{});
  spec.params["projector_width"] = "wide";
  EXPECT_THROW(NumPatterns(spec), InputError);
  try {
    NumPatterns(spec);
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("projector_width"));
  }
  spec = ToSpec(GrayCodeOptions{});
  spec.params.erase("inverses");
  try {
    NumPatterns(spec);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("'inverses' is missing"));
  }
  spec = ToSpec(GrayCodeOptions{});
  spec.family = "sinusoid";
  try {
    NumPatterns(spec);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("unknown pattern family 'sinusoid'"));
  }
  spec = ToSpec(GrayCodeOptions{});
  try {
    RenderPattern(spec, 42);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("pattern 42 does not exist; the sequence has 42 patterns"));
  }
}

}  // namespace
}  // namespace stria
