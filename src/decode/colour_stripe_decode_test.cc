#include "decode/colour_stripe_decode.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "sim/sim_rig.h"
#include "util/error.h"

namespace stria {
namespace {

using testing::HasSubstr;

// Half-size rig (camera 640x512, projector 512x384) with 4 px stripes: the default k 5, n 3 sequence of 128
// stripes fills the projector's 512 columns, about 4.8 camera pixels a stripe at 500 mm.
constexpr double kScale = 0.5;

ColourStripeOptions HalfPattern() {
  ColourStripeOptions pattern;
  pattern.projector_width = 512;
  pattern.projector_height = 384;
  pattern.stripe_width_px = 4;
  return pattern;
}

SimRigOptions HalfRig(const std::string& scene) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(kScale);
  options.scene.name = scene;
  options.seed = 11;
  return options;
}

cv::Mat LitMask(const SimRig& rig) {
  cv::Mat lit;
  cv::compare(rig.truth().label, static_cast<int>(TruthLabel::kLit), lit, cv::CMP_EQ);
  return lit;
}

struct Decoded {
  ColourStripeDecodeResult result;
  ColourLabelStats stats;
};

Decoded RunDecode(const SimRig& rig, const ColourStripeOptions& pattern, const ColourStripeDecodeOptions& options = {},
            const ColourResponse* response = nullptr) {
  const cv::Mat image = rig.Render(RenderColourStripeFrame(pattern, 0), 0);
  Decoded out;
  out.result = DecodeColourStripes(pattern, image, options, response);
  out.stats = EvaluateColourLabels(pattern, out.result, rig.truth().u, LitMask(rig));
  return out;
}

void Print(const char* name, const ColourLabelStats& stats) {
  std::printf("%-28s detected %6d labelled %6d evaluated %6d correct %.4f wrong %.4f\n", name, stats.detected,
              stats.labelled, stats.evaluated, stats.label_accuracy, stats.wrong_label_rate);
}

// The fraction of truly visible boundaries (per row, the boundaries whose column some lit pixel of the row
// sees; the transitions without spacing) that were labelled: coverage, so that a decoder that labels little cannot pass on accuracy alone.
double Coverage(const SimRig& rig, const ColourStripeOptions& pattern, const ColourStripeDecodeResult& result) {
  const ColourStripeLayout layout = MakeColourStripeLayout(pattern);
  const cv::Mat& u = rig.truth().u;
  const cv::Mat& label = rig.truth().label;
  long visible = 0, labelled = 0;
  std::vector<std::vector<char>> seen(static_cast<size_t>(u.rows),
                                      std::vector<char>(static_cast<size_t>(layout.NumBoundaries()), 0));
  for (int y = 0; y < u.rows; ++y) {
    for (int x = 2; x + 3 < u.cols; ++x) {
      const double a = static_cast<double>(u.at<float>(y, x)), b = static_cast<double>(u.at<float>(y, x + 1));
      // Resolvable stripes only: at least 3 camera pixels a stripe.
      if (!(std::isfinite(a) && std::isfinite(b)) || std::abs(b - a) > layout.BoundaryPitch() / 3.0) continue;
      bool lit = true;
      for (int k = -2; k <= 3; ++k) lit &= label.at<uint8_t>(y, x + k) == static_cast<uint8_t>(TruthLabel::kLit);
      if (!lit) continue;
      for (int j = 0; j < layout.NumBoundaries(); ++j) {
        const double c = layout.boundaries[static_cast<size_t>(j)].column;
        if ((a - c) * (b - c) <= 0) seen[static_cast<size_t>(y)][static_cast<size_t>(j)] = 1;
      }
    }
  }
  std::vector<std::vector<char>> got = seen;
  for (auto& row : got) std::fill(row.begin(), row.end(), 0);
  for (const ColourEdge& edge : result.edges) {
    if (edge.transition >= 0) got[static_cast<size_t>(edge.row)][static_cast<size_t>(edge.transition)] = 1;
  }
  for (size_t y = 0; y < seen.size(); ++y) {
    for (size_t j = 0; j < seen[y].size(); ++j) {
      visible += seen[y][j];
      labelled += seen[y][j] && got[y][j];
    }
  }
  return visible > 0 ? static_cast<double>(labelled) / visible : 0.0;
}

TEST(ColourStripeDecodeTest, NeutralSphereAndStep) {
  for (const char* scene : {"sphere", "step"}) {
    const SimRig rig(HalfRig(scene));
    const Decoded decoded = RunDecode(rig, HalfPattern());
    Print(scene, decoded.stats);
    const double coverage = Coverage(rig, HalfPattern(), decoded.result);
    std::printf("%-28s coverage of visible transitions %.4f\n", scene, coverage);
    EXPECT_GT(decoded.stats.evaluated, 20000) << scene;
    EXPECT_GE(decoded.stats.label_accuracy, 0.99) << scene;
    EXPECT_LE(decoded.stats.wrong_label_rate, 0.005) << scene;
    EXPECT_GE(coverage, 0.9) << scene;
  }
}

// Stripes with black gaps between them (4 px stripes, 4 px gaps: 64 stripes fill the 512 columns): every stripe
// edge against black is a boundary, the runs must be as long as the layout's unique window.
TEST(ColourStripeDecodeTest, SpacedStripesOnTheNeutralSphere) {
  ColourStripeOptions pattern = HalfPattern();
  pattern.spacing_px = 4;
  const SimRig rig(HalfRig("sphere"));
  const Decoded decoded = RunDecode(rig, pattern);
  Print("sphere, 4 px spacing", decoded.stats);
  const double coverage = Coverage(rig, pattern, decoded.result);
  std::printf("%-28s coverage of visible boundaries %.4f (unique window %d)\n", "sphere, 4 px spacing", coverage,
              MakeColourStripeLayout(pattern).unique_window);
  EXPECT_GT(decoded.stats.evaluated, 20000);
  EXPECT_GE(decoded.stats.label_accuracy, 0.99);
  EXPECT_LE(decoded.stats.wrong_label_rate, 0.005);
  EXPECT_GE(coverage, 0.9);
  // Every labelled edge carries the column of its boundary.
  const ColourStripeLayout layout = MakeColourStripeLayout(pattern);
  for (const ColourEdge& edge : decoded.result.edges) {
    if (edge.transition < 0) continue;
    ASSERT_LT(edge.transition, layout.NumBoundaries());
    const ColourStripeBoundary& boundary = layout.boundaries[static_cast<size_t>(edge.transition)];
    EXPECT_FLOAT_EQ(edge.u, static_cast<float>(boundary.column));
  }
}

TEST(ColourStripeDecodeTest, TexturedAlbedo) {
  for (const char* texture : {"checker", "noise"}) {
    SimRigOptions options = HalfRig("sphere");
    options.scene.texture = texture;
    options.scene.texture_period_mm = 8;
    options.scene.texture_contrast = 0.6;
    const SimRig rig(options);
    const Decoded decoded = RunDecode(rig, HalfPattern());
    Print(texture, decoded.stats);
    const double coverage = Coverage(rig, HalfPattern(), decoded.result);
    std::printf("%-28s coverage of visible transitions %.4f\n", texture, coverage);
    EXPECT_GT(decoded.stats.evaluated, 15000) << texture;
    EXPECT_GE(decoded.stats.label_accuracy, 0.95) << texture;
    // A checker of 8 mm squares at 60 % contrast puts a strong spurious edge every 3 stripes: runs break there and
    // coverage falls to about 55 %; value noise keeps 99 %. The labels kept stay right.
    EXPECT_GE(coverage, std::string(texture) == "checker" ? 0.5 : 0.95) << texture;
  }
}

// The thin bar before the backdrop shows its stripes out of order (the lit wall between its shadow and the bar
// holds transitions after the bar's): the single pass keeps one monotone alignment per row and loses a segment;
// the extra passes recover it. Segments: per row, maximal runs of correctly labelled edges of consecutive
// transitions.
TEST(ColourStripeDecodeTest, ExtraPassesRecoverOccludedSegments) {
  const SimRig rig(HalfRig("bar"));
  const cv::Mat image = rig.Render(RenderColourStripeFrame(HalfPattern(), 0), 0);
  const cv::Mat lit = LitMask(rig);
  struct Count {
    int segments = 0;
    int correct = 0;
    ColourLabelStats stats;
  };
  const auto count = [&](int passes) {
    ColourStripeDecodeOptions decode;
    decode.num_passes = passes;
    const ColourStripeDecodeResult result = DecodeColourStripes(HalfPattern(), image, decode);
    Count out;
    out.stats = EvaluateColourLabels(HalfPattern(), result, rig.truth().u, lit);
    const ColourStripeLayout layout = MakeColourStripeLayout(HalfPattern());
    int previous_row = -1, previous_transition = -2;
    for (const ColourEdge& edge : result.edges) {
      if (edge.transition < 0) continue;
      const int x = std::clamp(static_cast<int>(std::lround(edge.x)), 0, image.cols - 1);
      const float truth = rig.truth().u.at<float>(edge.row, x);
      if (!std::isfinite(truth) || std::abs(static_cast<double>(truth) - layout.TransitionColumn(edge.transition)) >= 2) {
        continue;
      }
      ++out.correct;
      if (edge.row != previous_row || edge.transition != previous_transition + 1) ++out.segments;
      previous_row = edge.row;
      previous_transition = edge.transition;
    }
    return out;
  };
  const Count one = count(1);
  const Count multi = count(3);
  std::printf("bar, 1 pass:   %d segments, %d correct edges; ", one.segments, one.correct);
  Print("", one.stats);
  std::printf("bar, 3 passes: %d segments, %d correct edges; ", multi.segments, multi.correct);
  Print("", multi.stats);
  // Measured (seed 11): 1478 -> 1665 segments, 39884 -> 40651 correct edges, no wrong label either way.
  EXPECT_GT(multi.segments, one.segments + 150);
  EXPECT_GT(multi.correct, one.correct + 500);
  EXPECT_GE(multi.stats.label_accuracy, 0.99);
  EXPECT_LE(multi.stats.wrong_label_rate, 0.005);
}

// A coloured object (reddish albedo) seen with colour cross-talk: the uncalibrated normalisation misreads weak
// channels; the measured response (from the black, red, green and blue frames) restores the labels.
TEST(ColourStripeDecodeTest, ColourCalibrationHelpsOnColouredAlbedo) {
  SimRigOptions options = HalfRig("sphere");
  options.scene.albedo_rgb = Eigen::Vector3d(1.0, 0.45, 0.3);
  options.scene.backdrop_albedo_rgb = Eigen::Vector3d(0.4, 0.8, 1.0);
  options.photometry.camera_response << 0.9, 0.25, 0.05, 0.2, 0.8, 0.2, 0.05, 0.3, 0.75;
  const SimRig rig(options);
  ColourStripeOptions pattern = HalfPattern();
  pattern.calibration_frames = true;
  const cv::Mat image = rig.Render(RenderColourStripeFrame(pattern, 0), 0);
  const ColourResponse response =
      EstimateColourResponse(rig.Render(RenderColourStripeFrame(pattern, 2), 2),
                             rig.Render(RenderColourStripeFrame(pattern, 3), 3),
                             rig.Render(RenderColourStripeFrame(pattern, 4), 4),
                             rig.Render(RenderColourStripeFrame(pattern, 5), 5), "sim");
  const ColourStripeDecodeResult plain = DecodeColourStripes(pattern, image);
  const ColourStripeDecodeResult calibrated = DecodeColourStripes(pattern, image, {}, &response);
  const ColourLabelStats plain_stats = EvaluateColourLabels(pattern, plain, rig.truth().u, LitMask(rig));
  const ColourLabelStats calibrated_stats = EvaluateColourLabels(pattern, calibrated, rig.truth().u, LitMask(rig));
  Print("coloured, uncalibrated", plain_stats);
  Print("coloured, calibrated", calibrated_stats);
  const double plain_coverage = Coverage(rig, pattern, plain);
  const double calibrated_coverage = Coverage(rig, pattern, calibrated);
  std::printf("coverage uncalibrated %.4f calibrated %.4f\n", plain_coverage, calibrated_coverage);
  EXPECT_GE(calibrated_stats.label_accuracy, 0.99);
  EXPECT_LE(calibrated_stats.wrong_label_rate, 0.005);
  EXPECT_GT(calibrated_coverage, plain_coverage + 0.05);
  EXPECT_GE(calibrated_coverage, 0.9);
}

TEST(ColourStripeDecodeTest, BadInputGetsClearErrors) {
  const ColourStripeOptions pattern = HalfPattern();
  const cv::Mat grey(512, 640, CV_8UC1, cv::Scalar(90));
  try {
    DecodeColourStripes(pattern, grey, {}, nullptr, "frames/v0_000_stripes.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("frames/v0_000_stripes.png: the image has 1 channel(s); colour stripes need"));
  }
  cv::Mat grey_bgr;
  cv::merge(std::vector<cv::Mat>{grey, grey, grey}, grey_bgr);
  try {
    DecodeColourStripes(pattern, grey_bgr, {}, nullptr, "frame.png");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("frame.png: the image is grey (its three channels are equal)"));
  }
  const cv::Mat colour(100, 80, CV_8UC3, cv::Scalar(10, 200, 30));
  try {
    DecodeColourStripes(pattern, colour, {}, nullptr, "frame.png", cv::Size(640, 512));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("frame.png: the image is 80x100 but the camera is 640x512"));
  }
  ColourStripeDecodeOptions bad;
  bad.beta = 0.1;
  try {
    DecodeColourStripes(pattern, colour, bad);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("beta = 0.1; must be > 0.2"));
  }
}

// The CodeMap: u at edge pixels matches the truth to a fraction of a projector pixel; dense fills between edges.
// Gross errors (> 2 px) are pixels at shadow and occlusion boundaries.
TEST(ColourStripeDecodeTest, CodeMapMatchesTruth) {
  const SimRig rig(HalfRig("sphere"));
  const cv::Mat image = rig.Render(RenderColourStripeFrame(HalfPattern(), 0), 0);
  for (const bool dense : {false, true}) {
    ColourStripeDecodeOptions options;
    options.dense = dense;
    const ColourStripeDecodeResult result = DecodeColourStripes(HalfPattern(), image, options);
    const cv::Mat lit = LitMask(rig);
    double sum2 = 0;
    int count = 0, gross = 0;
    for (int y = 0; y < image.rows; ++y) {
      for (int x = 0; x < image.cols; ++x) {
        const float u = result.codes.u.at<float>(y, x);
        const float truth = rig.truth().u.at<float>(y, x);
        if (!std::isfinite(u) || !std::isfinite(truth) || lit.at<uint8_t>(y, x) == 0) continue;
        const double error = static_cast<double>(u) - static_cast<double>(truth);
        if (std::abs(error) > 2) {
          ++gross;
          continue;
        }
        sum2 += error * error;
        ++count;
      }
    }
    const double rms = std::sqrt(sum2 / std::max(count, 1));
    std::printf("codemap dense %d: %d pixels, u RMS %.3f px, gross (> 2 px) %d\n", dense, count, rms, gross);
    EXPECT_LT(rms, 0.3);
    EXPECT_LT(gross, count / 200);
    EXPECT_GT(count, dense ? 100000 : 20000);
  }
}

// A colour camera's sampling of the BGR render: YUYV 4:2:2 (BT.601 studio range, chroma of each pixel pair's
// mean, as capture/fake_v4l2_device.cc writes it) converted back by OpenCV as capture/v4l2_camera.cc does, or an
// RGGB mosaic demosaiced bilinearly.
cv::Mat ThroughYuyv(const cv::Mat& bgr) {
  cv::Mat packed(bgr.rows, bgr.cols, CV_8UC2);
  const auto clamp8 = [](double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); };
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const cv::Vec3b own = bgr.at<cv::Vec3b>(y, x);
      const int first = x - x % 2;
      const cv::Vec3b p0 = bgr.at<cv::Vec3b>(y, first), p1 = bgr.at<cv::Vec3b>(y, std::min(first + 1, bgr.cols - 1));
      const double r = 0.5 * (p0[2] + p1[2]), g = 0.5 * (p0[1] + p1[1]), b = 0.5 * (p0[0] + p1[0]);
      cv::Vec2b& out = packed.at<cv::Vec2b>(y, x);
      out[0] = clamp8(16 + 0.257 * own[2] + 0.504 * own[1] + 0.098 * own[0]);
      out[1] = x % 2 == 0 ? clamp8(128 - 0.148 * r - 0.291 * g + 0.439 * b) : clamp8(128 + 0.439 * r - 0.368 * g - 0.071 * b);
    }
  }
  cv::Mat out;
  cv::cvtColor(packed, out, cv::COLOR_YUV2BGR_YUYV);
  return out;
}

cv::Mat ThroughRggb(const cv::Mat& bgr) {
  cv::Mat raw(bgr.rows, bgr.cols, CV_8UC1);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const int channel = (y % 2 == 0 && x % 2 == 0) ? 2 : ((y % 2 == 1 && x % 2 == 1) ? 0 : 1);  // BGR index
      raw.at<uint8_t>(y, x) = bgr.at<cv::Vec3b>(y, x)[channel];
    }
  }
  cv::Mat out;
  cv::cvtColor(raw, out, cv::COLOR_BayerBG2BGR);  // OpenCV names V4L2's RGGB by its second row: BG
  return out;
}

// The RMS (and mean) of labelled edges' x against the true crossing of their column u_j on their row (linear
// between the two lit pixels whose true u straddles u_j), per edge signs class: [0] all, [1] green changes,
// [2] red and/or blue only.
struct EdgeErrors {
  double rms[3] = {0, 0, 0};
  double mean[3] = {0, 0, 0};
  int count[3] = {0, 0, 0};
  int large = 0;  // edges off by more than 0.5 px
};
EdgeErrors EdgeErrorsAgainstTruth(const SimRig& rig, const ColourStripeOptions& pattern,
                                  const ColourStripeDecodeResult& result) {
  const ColourStripeLayout layout = MakeColourStripeLayout(pattern);
  const cv::Mat& u = rig.truth().u;
  const cv::Mat lit = LitMask(rig);
  double sum[3] = {0, 0, 0}, sum2[3] = {0, 0, 0};
  EdgeErrors out;
  for (const ColourEdge& edge : result.edges) {
    if (edge.transition < 0) continue;
    const double edge_u = static_cast<double>(edge.u);
    const int x0 = static_cast<int>(std::floor(edge.x)) - 1;
    double truth = std::nan("");
    for (int x = std::max(x0, 0); x <= x0 + 2 && x + 1 < u.cols; ++x) {
      const double a = static_cast<double>(u.at<float>(edge.row, x));
      const double b = static_cast<double>(u.at<float>(edge.row, x + 1));
      if (!lit.at<uint8_t>(edge.row, x) || !lit.at<uint8_t>(edge.row, x + 1)) continue;
      if (std::isfinite(a) && std::isfinite(b) && b != a && (a - edge_u) * (b - edge_u) <= 0) {
        truth = x + (edge_u - a) / (b - a);
      }
    }
    if (!std::isfinite(truth)) continue;
    const double error = static_cast<double>(edge.x) - truth;
    if (std::abs(error) > 1.5) continue;  // a wrong label or a broken truth crossing
    if (std::abs(error) > 0.5) ++out.large;
    const int cls = layout.boundaries[static_cast<size_t>(edge.transition)].signs[1] != 0 ? 1 : 2;
    for (const int k : {0, cls}) {
      sum[k] += error;
      sum2[k] += error * error;
      ++out.count[k];
    }
  }
  for (int k = 0; k < 3; ++k) {
    if (out.count[k] == 0) continue;
    out.mean[k] = sum[k] / out.count[k];
    out.rms[k] = std::sqrt(sum2[k] / out.count[k]);
  }
  return out;
}

// Edges through a colour camera's sampling (quarter-size rig: camera 320x256, projector 256x192, 4 px stripes,
// the tilted plane): placed by the sampling's model (ColourSampling), against the true crossings, within 1.5x
// of the full-colour render's positions; placed as on a full-colour image, several times worse. Labels are
// the same either way (the sampling changes only the positions; edges whose fit fails or whose window leaves the
// image lose their label: at most 5 % of them).
TEST(ColourStripeDecodeTest, EdgesThroughYuyvAndBayerSampling) {
  EXPECT_EQ(ColourSamplingOfPixelFormat("YUYV"), ColourSampling::kLumaChroma422);
  EXPECT_EQ(ColourSamplingOfPixelFormat("RGGB"), ColourSampling::kBayerRggb);
  EXPECT_EQ(ColourSamplingOfPixelFormat("BA81"), ColourSampling::kBayerBggr);
  EXPECT_EQ(ColourSamplingOfPixelFormat("GR16"), ColourSampling::kBayerGrbg);
  EXPECT_EQ(ColourSamplingOfPixelFormat("MJPG"), ColourSampling::kFull);
  EXPECT_EQ(ColourSamplingOfPixelFormat(""), ColourSampling::kFull);
  SimRigOptions rig_options = HalfRig("plane");
  rig_options.rig = ScaledSimCalibration(0.25);
  ColourStripeOptions pattern = HalfPattern();
  pattern.projector_width = 256;
  pattern.projector_height = 192;
  const SimRig rig(rig_options);
  const cv::Mat image = rig.Render(RenderColourStripeFrame(pattern, 0), 0);
  ColourStripeDecodeOptions options;
  options.edge_smoothing_rows = 0;  // the positions themselves
  const ColourStripeDecodeResult full = DecodeColourStripes(pattern, image, options);
  const EdgeErrors direct = EdgeErrorsAgainstTruth(rig, pattern, full);
  std::printf("full colour: edge x RMS %.3f px (green %.3f, red/blue %.3f), mean %+.3f, %d edges, %d off by > 0.5 px\n",
              direct.rms[0], direct.rms[1], direct.rms[2], direct.mean[0], direct.count[0], direct.large);
  struct Case {
    const char* name;
    cv::Mat image;
    ColourSampling sampling;
  };
  for (const Case& c : {Case{"YUYV", ThroughYuyv(image), ColourSampling::kLumaChroma422},
                        Case{"RGGB", ThroughRggb(image), ColourSampling::kBayerRggb}}) {
    SCOPED_TRACE(c.name);
    EdgeErrors errors[2];
    for (const int modelled : {0, 1}) {
      options.sampling = modelled ? c.sampling : ColourSampling::kFull;
      const ColourStripeDecodeResult result = DecodeColourStripes(pattern, c.image, options);
      errors[modelled] = EdgeErrorsAgainstTruth(rig, pattern, result);
      const ColourLabelStats stats = EvaluateColourLabels(pattern, result, rig.truth().u, LitMask(rig));
      std::printf("%s decoded as %s: edge x RMS %.3f px (green %.3f, red/blue %.3f), mean %+.3f, %d edges, %d off "
                  "by > 0.5 px; labels %.4f right\n",
                  c.name, ColourSamplingName(options.sampling), errors[modelled].rms[0], errors[modelled].rms[1],
                  errors[modelled].rms[2], errors[modelled].mean[0], errors[modelled].count[0],
                  errors[modelled].large, stats.label_accuracy);
      EXPECT_GE(stats.label_accuracy, 0.999);
      EXPECT_GE(errors[modelled].count[0], direct.count[0] * 95 / 100);
    }
    EXPECT_LT(errors[1].rms[0], 1.5 * direct.rms[0]);
    EXPECT_GT(errors[0].rms[0], 3 * direct.rms[0]);  // what the model removes
    EXPECT_LT(std::abs(errors[1].mean[0]), 0.02);    // no bias
    EXPECT_LT(errors[1].large, errors[1].count[0] / 500);
  }
}

}  // namespace
}  // namespace stria
