#include "triangulate/colour_edges.h"

#include <cmath>
#include <cstdio>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "decode/gray_decode.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "util/error.h"

namespace stria {
namespace {

using testing::HasSubstr;

// Distances of the valid points of `depth` to the scene's plane (surface 1): RMS and count.
struct PlaneNoise {
  double rms_mm = 0;
  int points = 0;
  int gross = 0;  // farther than 1 mm
};
PlaneNoise NoiseToPlane(const SimRig& rig, const DepthResult& depth) {
  const ScenePrimitive& plane = rig.truth().primitives.at(0);
  double sum2 = 0;
  PlaneNoise out;
  for (int y = 0; y < depth.points.rows; ++y) {
    for (int x = 0; x < depth.points.cols; ++x) {
      const cv::Vec3f p = depth.points.at<cv::Vec3f>(y, x);
      if (!std::isfinite(p[2])) continue;
      const double distance = plane.normal.dot(Eigen::Vector3d(p[0], p[1], p[2])) - plane.offset;
      if (std::abs(distance) > 1.0) {
        ++out.gross;
        continue;
      }
      sum2 += distance * distance;
      ++out.points;
    }
  }
  out.rms_mm = std::sqrt(sum2 / std::max(out.points, 1));
  return out;
}

// Depth noise on the tilted plane at the same stripe width (4 projector px on the half-size rig): colour-stripe
// edges against Gray code (columns, lowest bit 2: blocks of 4 px) with sub-pixel edges.
TEST(ColourEdgesTest, PlaneDepthNoiseComparedWithGrayCode) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.5);
  options.scene.name = "plane";
  options.seed = 5;
  const SimRig rig(options);

  ColourStripeOptions stripes;
  stripes.projector_width = 512;
  stripes.projector_height = 384;
  stripes.stripe_width_px = 4;
  const ColourStripeDecodeResult decoded =
      DecodeColourStripes(stripes, rig.Render(RenderColourStripeFrame(stripes, 0), 0));
  const DepthResult colour = TriangulateColourEdges(options.rig, decoded);
  const PlaneNoise colour_noise = NoiseToPlane(rig, colour);

  GrayCodeOptions gray;
  gray.projector_width = 512;
  gray.projector_height = 384;
  gray.rows = false;
  gray.lowest_bit = 2;
  const std::vector<GrayFrame> frames = GrayCodeFrames(gray);
  std::vector<cv::Mat> images;
  for (size_t i = 0; i < frames.size(); ++i) {
    images.push_back(rig.Render(RenderGrayFrame(gray, frames[i]), static_cast<int>(i)));
  }
  const CodeMap gray_codes = DecodeGray(gray, images);
  const DepthResult gray_depth = Triangulate(options.rig, gray_codes);
  const PlaneNoise gray_noise = NoiseToPlane(rig, gray_depth);

  std::printf("plane depth noise: colour stripes %.4f mm (%d points, %d > 1 mm), Gray + sub-pixel %.4f mm "
              "(%d points, %d > 1 mm), ratio %.2f\n",
              colour_noise.rms_mm, colour_noise.points, colour_noise.gross, gray_noise.rms_mm, gray_noise.points,
              gray_noise.gross, colour_noise.rms_mm / gray_noise.rms_mm);
  EXPECT_GT(colour_noise.points, 20000);
  EXPECT_LT(colour_noise.gross, colour_noise.points / 1000);
  EXPECT_LT(colour_noise.rms_mm, 0.07);
  // Issue 5 aims at <= 2x Gray code's noise. Measured (seed 5): 0.053 vs 0.036 mm, 1.46x, with the Gaussian
  // (log-parabola) sub-pixel edge; the linear mid-level crossing it replaced gave 0.094 mm, 2.6x.
  EXPECT_LT(colour_noise.rms_mm, 2.0 * gray_noise.rms_mm);

  // Spaced stripes (4 px stripes, 4 px black gaps), end to end: pattern, render, decode, triangulate.
  stripes.spacing_px = 4;
  const DepthResult spaced = TriangulateColourEdges(
      options.rig, DecodeColourStripes(stripes, rig.Render(RenderColourStripeFrame(stripes, 0), 0)));
  const PlaneNoise spaced_noise = NoiseToPlane(rig, spaced);
  std::printf("plane depth noise, 4 px stripes with 4 px spacing: %.4f mm (%d points, %d > 1 mm)\n",
              spaced_noise.rms_mm, spaced_noise.points, spaced_noise.gross);
  EXPECT_GT(spaced_noise.points, 20000);
  EXPECT_LT(spaced_noise.gross, spaced_noise.points / 1000);
  EXPECT_LT(spaced_noise.rms_mm, 0.07);
}

// The edge points agree with the CodeMap path (Triangulate on the decoder's u at pixel centres) to within the
// plane's depth change across half a pixel.
TEST(ColourEdgesTest, AgreesWithCodeMapTriangulation) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.5);
  options.scene.name = "sphere";
  const SimRig rig(options);
  ColourStripeOptions stripes;
  stripes.projector_width = 512;
  stripes.projector_height = 384;
  stripes.stripe_width_px = 4;
  const ColourStripeDecodeResult decoded =
      DecodeColourStripes(stripes, rig.Render(RenderColourStripeFrame(stripes, 0), 0));
  const DepthResult edges = TriangulateColourEdges(options.rig, decoded);
  const DepthResult pixels = Triangulate(options.rig, decoded.codes);
  int both = 0, far = 0;
  for (int y = 0; y < edges.depth.rows; ++y) {
    for (int x = 0; x < edges.depth.cols; ++x) {
      const float a = edges.depth.at<float>(y, x), b = pixels.depth.at<float>(y, x);
      if (!std::isfinite(a) || !std::isfinite(b)) continue;
      ++both;
      far += std::abs(static_cast<double>(a) - static_cast<double>(b)) > 1.0;
    }
  }
  std::printf("edge vs pixel-centre triangulation: %d points in both, %d differ by > 1 mm\n", both, far);
  EXPECT_GT(both, 20000);
  EXPECT_LT(far, both / 200);
  EXPECT_GT(edges.num_points, 20000);

  RigCalibration wrong = options.rig;
  wrong.camera.width = 100;
  try {
    TriangulateColourEdges(wrong, decoded);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("calibration: its camera is 100x512 but the decoded image is 640x512"));
  }
}

}  // namespace
}  // namespace stria
