#include "decode/gray_decode.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/structured_light.hpp>

#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/test_util.h"

namespace stria {
namespace {

using testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;
constexpr uint8_t kValid = static_cast<uint8_t>(CodeLabel::kValid);

// ---- Synthetic captures with exactly known projector coordinates ----

// The projector coordinate seen by camera point (x, y) (pixel-centre convention on both sides):
// u = u0 + ux x + uy y + uxx (x - cx)^2, v likewise. Exact truth for every camera pixel centre.
struct Mapping {
  double u0 = 300, ux = 0.8 * std::cos(3 * kPi / 180), uy = -0.8 * std::sin(3 * kPi / 180), uxx = 2e-5;
  double v0 = 200, vx = 0.8 * std::sin(3 * kPi / 180), vy = 0.8 * std::cos(3 * kPi / 180), vyy = 1e-5;
  double cx = 200, cy = 150;
  double U(double x, double y) const { return u0 + ux * x + uy * y + uxx * (x - cx) * (x - cx); }
  double V(double x, double y) const { return v0 + vx * x + vy * y + vyy * (y - cy) * (y - cy); }
};

struct Scene {
  int width = 400;   // camera pixels
  int height = 300;
  Mapping mapping;
  int supersampling = 4;    // samples per camera pixel per axis (area integration)
  double blur_sigma = 0.7;  // camera pixels (defocus)
  double gain = 0.64;       // a lit projector pixel, fraction of full scale (projector 0.8 x albedo 0.8)
  double ambient = 0.08;    // fraction of full scale (ambient 0.1 x albedo 0.8)
  double noise = 0.01;      // Gaussian noise sigma, fraction of full scale
  int bit_depth = 8;
  cv::Mat gain_map;         // optional CV_64FC1 per-pixel factor on `gain` (shadows, bright spots)
  // Optional extra light per frame (fraction of full scale), given the projector image: global illumination.
  std::function<cv::Mat(const cv::Mat& projector_image)> global;
};

// Renders each frame of `code` as seen by the camera of `scene`.
std::vector<cv::Mat> RenderCaptures(const GrayCodeOptions& code, const Scene& scene) {
  const int s = scene.supersampling;
  const int pw = code.projector_width;
  const int ph = code.projector_height;
  // The projector pixel under every sub-sample of every camera pixel, -1 outside the projector.
  std::vector<int> samples(static_cast<size_t>(scene.width) * scene.height * s * s);
  size_t k = 0;  // pixel-major, then sub-samples
  for (int y = 0; y < scene.height; ++y) {
    for (int x = 0; x < scene.width; ++x) {
      for (int j = 0; j < s; ++j) {
        for (int i = 0; i < s; ++i) {
          const double sx = x - 0.5 + (i + 0.5) / s;
          const double sy = y - 0.5 + (j + 0.5) / s;
          const int pu = static_cast<int>(std::floor(scene.mapping.U(sx, sy) + 0.5));
          const int pv = static_cast<int>(std::floor(scene.mapping.V(sx, sy) + 0.5));
          samples[k++] = pu >= 0 && pu < pw && pv >= 0 && pv < ph ? pv * pw + pu : -1;
        }
      }
    }
  }
  const double full = scene.bit_depth == 8 ? 255.0 : 65535.0;
  std::normal_distribution<double> noise(0.0, scene.noise);
  std::vector<cv::Mat> frames;
  for (const GrayFrame& frame : GrayCodeFrames(code)) {
    const cv::Mat projector = RenderGrayFrame(code, frame);
    const uint8_t* lit = projector.ptr<uint8_t>();
    cv::Mat light(scene.height, scene.width, CV_64FC1);
    cv::parallel_for_(cv::Range(0, scene.height), [&](const cv::Range& rows) {
      for (int y = rows.start; y < rows.end; ++y) {
        const int* sample = samples.data() + static_cast<size_t>(y) * scene.width * s * s;
        double* row = light.ptr<double>(y);
        for (int x = 0; x < scene.width; ++x) {
          int sum = 0;
          for (int n = 0; n < s * s; ++n, ++sample) sum += *sample >= 0 ? lit[*sample] : 0;
          row[x] = sum / (255.0 * s * s);
        }
      }
    });
    if (scene.blur_sigma > 0) cv::GaussianBlur(light, light, cv::Size(), scene.blur_sigma);
    light *= scene.gain;
    if (!scene.gain_map.empty()) light = light.mul(scene.gain_map);
    if (scene.global) light += scene.global(projector);
    cv::Mat image(scene.height, scene.width, scene.bit_depth == 8 ? CV_8UC1 : CV_16UC1);
    for (int y = 0; y < scene.height; ++y) {
      const double* row = light.ptr<double>(y);
      for (int x = 0; x < scene.width; ++x) {
        const double value = (scene.ambient + row[x] + (scene.noise > 0 ? noise(TestRng()) : 0.0)) * full;
        const double q = std::clamp(std::round(value), 0.0, full);
        if (scene.bit_depth == 8) {
          image.ptr<uint8_t>(y)[x] = static_cast<uint8_t>(q);
        } else {
          image.ptr<uint16_t>(y)[x] = static_cast<uint16_t>(q);
        }
      }
    }
    frames.push_back(image);
  }
  return frames;
}

// The projector images themselves as captures: camera pixel (x, y) sees projector pixel (x, y).
std::vector<cv::Mat> IdentityCaptures(const GrayCodeOptions& code, int bit_depth = 8) {
  std::vector<cv::Mat> frames;
  for (const GrayFrame& frame : GrayCodeFrames(code)) {
    cv::Mat image = RenderGrayFrame(code, frame);
    if (bit_depth == 16) image.convertTo(image, CV_16UC1, 257.0);
    frames.push_back(image);
  }
  return frames;
}

struct Metrics {
  double u_rms = 0;
  double v_rms = 0;
  double gross_rate = 0;  // decoded pixels more than 1 projector pixel off on either axis
  double coverage = 0;    // decoded pixels / pixels considered
  int considered = 0;
};

// Errors against the mapping over the pixels where `consider` (CV_8UC1, empty = all) is set.
Metrics Evaluate(const CodeMap& codes, const Scene& scene, const cv::Mat& consider = cv::Mat()) {
  Metrics m;
  double su = 0, sv = 0;
  int decoded = 0, gross = 0;
  for (int y = 0; y < scene.height; ++y) {
    for (int x = 0; x < scene.width; ++x) {
      if (!consider.empty() && consider.at<uint8_t>(y, x) == 0) continue;
      ++m.considered;
      if (codes.label.at<uint8_t>(y, x) != kValid) continue;
      ++decoded;
      bool is_gross = false;
      if (codes.HasU()) {
        const double e = static_cast<double>(codes.u.at<float>(y, x)) - scene.mapping.U(x, y);
        su += e * e;
        is_gross |= std::abs(e) > 1.0;
      }
      if (codes.HasV()) {
        const double e = static_cast<double>(codes.v.at<float>(y, x)) - scene.mapping.V(x, y);
        sv += e * e;
        is_gross |= std::abs(e) > 1.0;
      }
      gross += is_gross ? 1 : 0;
    }
  }
  m.u_rms = std::sqrt(su / std::max(decoded, 1));
  m.v_rms = std::sqrt(sv / std::max(decoded, 1));
  m.gross_rate = static_cast<double>(gross) / std::max(decoded, 1);
  m.coverage = static_cast<double>(decoded) / std::max(m.considered, 1);
  return m;
}

// Checks that every pixel decodes to exactly its own projector pixel (identity captures).
void ExpectIdentity(const CodeMap& codes, const GrayCodeOptions& code, const std::string& what) {
  int wrong = 0;
  for (int y = 0; y < codes.label.rows; ++y) {
    for (int x = 0; x < codes.label.cols; ++x) {
      bool ok = codes.label.at<uint8_t>(y, x) == kValid;
      if (code.columns) ok = ok && std::abs(codes.u.at<float>(y, x) - static_cast<float>(x)) < 1e-4f;
      if (code.rows) ok = ok && std::abs(codes.v.at<float>(y, x) - static_cast<float>(y)) < 1e-4f;
      wrong += ok ? 0 : 1;
    }
  }
  EXPECT_EQ(wrong, 0) << what;
  EXPECT_EQ(codes.HasU(), code.columns) << what;
  EXPECT_EQ(codes.HasV(), code.rows) << what;
}

GrayCodeOptions Projector(int width, int height) {
  GrayCodeOptions code;
  code.projector_width = width;
  code.projector_height = height;
  return code;
}

// ---- Integer codes on exact input ----

TEST(GrayDecodeTest, IdentityCapturesDecodeExactlyForEveryProjectorSize) {
  const int sizes[][2] = {{1024, 768}, {1280, 800}, {1920, 1080}, {912, 1140}, {800, 600}};
  for (const auto& size : sizes) {
    const GrayCodeOptions code = Projector(size[0], size[1]);
    const std::vector<cv::Mat> frames = IdentityCaptures(code);
    const std::string what = std::to_string(size[0]) + "x" + std::to_string(size[1]);
    GrayDecodeOptions options;
    options.subpixel = false;
    const CodeMap integer = DecodeGray(code, frames, options);
    ExpectIdentity(integer, code, what + " integer");
    EXPECT_EQ(integer.projector_width, size[0]);
    EXPECT_EQ(integer.projector_height, size[1]);
    EXPECT_EQ(integer.NumValid(), size[0] * size[1]);
    // Noise-free: every margin is the full contrast.
    double min_confidence = 1.0;
    cv::minMaxLoc(integer.confidence, &min_confidence);
    EXPECT_EQ(min_confidence, 1.0) << what;
    // Edges sit exactly half-way between pixels, so the sub-pixel result is the same.
    ExpectIdentity(DecodeGray(code, frames), code, what + " subpixel");
  }
}

TEST(GrayDecodeTest, SixteenBitIdentityCapturesDecodeExactly) {
  for (const auto& code : {Projector(912, 1140)}) {
    const std::vector<cv::Mat> frames = IdentityCaptures(code, 16);
    ASSERT_EQ(frames[0].type(), CV_16UC1);
    GrayDecodeOptions options;
    options.subpixel = false;
    ExpectIdentity(DecodeGray(code, frames, options), code, "16 bit integer");
    ExpectIdentity(DecodeGray(code, frames), code, "16 bit subpixel");
  }
}

TEST(GrayDecodeTest, SequenceVariantsDecodeExactly) {
  struct Variant {
    std::string name;
    std::function<void(GrayCodeOptions*)> apply;
  };
  const std::vector<Variant> variants = {
      {"lsb first", [](GrayCodeOptions* c) { c->msb_first = false; }},
      {"columns only", [](GrayCodeOptions* c) { c->rows = false; }},
      {"rows only", [](GrayCodeOptions* c) { c->columns = false; }},
      {"rows first", [](GrayCodeOptions* c) { c->columns_first = false; }},
      {"no inverses", [](GrayCodeOptions* c) { c->inverses = false; }},
      {"no inverses, white/black last",
       [](GrayCodeOptions* c) {
         c->inverses = false;
         c->white_black = GrayCodeOptions::WhiteBlack::kLast;
       }},
      {"no white/black", [](GrayCodeOptions* c) { c->white_black = GrayCodeOptions::WhiteBlack::kNone; }},
      {"opencv order", [](GrayCodeOptions* c) { *c = OpenCvGrayCodeOrder(c->projector_width, c->projector_height); }},
  };
  for (const Variant& variant : variants) {
    for (const int bit_depth : {8, 16}) {
      GrayCodeOptions code = Projector(640, 480);
      variant.apply(&code);
      const std::vector<cv::Mat> frames = IdentityCaptures(code, bit_depth);
      const std::string what = variant.name + ", " + std::to_string(bit_depth) + " bit";
      GrayDecodeOptions options;
      options.subpixel = false;
      ExpectIdentity(DecodeGray(code, frames, options), code, what + ", integer");
      ExpectIdentity(DecodeGray(code, frames), code, what + ", subpixel");
    }
  }
}

TEST(GrayDecodeTest, LowestBitResolvesBlocksAndSubpixelRestoresPixels) {
  // 1001 columns: the last block of 8 (1000..1007) holds one projector column only.
  GrayCodeOptions code = Projector(1001, 601);
  code.lowest_bit = 3;
  const std::vector<cv::Mat> frames = IdentityCaptures(code);
  GrayDecodeOptions options;
  options.subpixel = false;
  const CodeMap integer = DecodeGray(code, frames, options);
  int wrong = 0;
  for (int y = 0; y < code.projector_height; ++y) {
    for (int x = 0; x < code.projector_width; ++x) {
      const auto centre = [](int p, int size) {
        const int start = p / 8 * 8;
        return 0.5f * static_cast<float>(start + std::min(start + 7, size - 1));
      };
      const bool ok = integer.label.at<uint8_t>(y, x) == kValid &&
                      integer.u.at<float>(y, x) == centre(x, code.projector_width) &&
                      integer.v.at<float>(y, x) == centre(y, code.projector_height);
      wrong += ok ? 0 : 1;
    }
  }
  EXPECT_EQ(wrong, 0);
  // The block edges are exact, so interpolating between them gives back every pixel.
  ExpectIdentity(DecodeGray(code, frames), code, "lowest_bit 3, subpixel");
}

TEST(GrayDecodeTest, NonContinuousFramesDecodeLikeContinuousOnes) {
  const GrayCodeOptions code = Projector(640, 480);
  std::vector<cv::Mat> views;
  for (const cv::Mat& frame : IdentityCaptures(code)) {
    cv::Mat padded(frame.rows + 4, frame.cols + 10, CV_8UC1, cv::Scalar(77));
    frame.copyTo(padded(cv::Rect(3, 2, frame.cols, frame.rows)));
    views.push_back(padded(cv::Rect(3, 2, frame.cols, frame.rows)));
    ASSERT_FALSE(views.back().isContinuous());
  }
  ExpectIdentity(DecodeGray(code, views), code, "ROI views");
}

TEST(GrayDecodeTest, CodesBeyondTheProjectorAreOutOfRange) {
  // Stripes of a 1024 x 768 projector decoded as an 800 x 600 one (same number of bits).
  const std::vector<cv::Mat> frames = IdentityCaptures(Projector(1024, 768));
  const GrayCodeOptions code = Projector(800, 600);
  GrayDecodeOptions options;
  options.subpixel = false;
  const CodeMap codes = DecodeGray(code, frames, options);
  int wrong = 0;
  for (int y = 0; y < 768; ++y) {
    for (int x = 0; x < 1024; ++x) {
      const bool inside = x < 800 && y < 600;
      const uint8_t expected = inside ? kValid : static_cast<uint8_t>(CodeLabel::kOutOfRange);
      bool ok = codes.label.at<uint8_t>(y, x) == expected;
      if (inside) ok = ok && codes.u.at<float>(y, x) == static_cast<float>(x);
      if (!inside) ok = ok && std::isnan(codes.u.at<float>(y, x)) && codes.confidence.at<float>(y, x) == 0.0f;
      wrong += ok ? 0 : 1;
    }
  }
  EXPECT_EQ(wrong, 0);
}

// ---- The fast integer pass against a plain per-pixel reference ----

// The integer decode of gray_decode.h written out per pixel, with none of the tiling, bit grouping or lane
// tricks of gray_decode.cc (robust_bits not covered). Its labels, confidences and block centres are what the fast
// path must reproduce exactly.
CodeMap ReferenceIntegerDecode(const GrayCodeOptions& code, const std::vector<cv::Mat>& frames,
                               const GrayDecodeOptions& options) {
  const std::vector<GrayFrame> sequence = GrayCodeFrames(code);
  const bool eight_bit = frames[0].type() == CV_8UC1;
  const double full = eight_bit ? 255.0 : 65535.0;
  const int kmax = eight_bit ? 255 : 65535;
  const auto levels = [&](double fraction) { return static_cast<int>(std::ceil(fraction * full - 1e-9)); };
  const int min_contrast = levels(options.min_contrast);
  const int saturation = options.saturation >= 1.0 ? kmax + 1 : levels(options.saturation);
  const float margin_scale = code.inverses ? 1.0f : 2.0f;
  const int min_margin = std::min(kmax, levels(options.min_bit_margin / static_cast<double>(margin_scale)));
  const auto at = [&](int f, int x, int y) {
    return eight_bit ? static_cast<int>(frames[static_cast<size_t>(f)].at<uint8_t>(y, x))
                     : static_cast<int>(frames[static_cast<size_t>(f)].at<uint16_t>(y, x));
  };
  const int size[2] = {code.projector_width, code.projector_height};
  struct Bit {
    int axis, bit, pattern, inverse;  // frame indices; inverse -1 without inverses
  };
  std::vector<Bit> bits;
  for (size_t f = 0; f < sequence.size(); ++f) {
    const GrayFrame& frame = sequence[f];
    if (frame.kind != GrayFrame::Kind::kBit || frame.inverse) continue;
    Bit bit{frame.axis == GrayAxis::kColumns ? 0 : 1, frame.bit, static_cast<int>(f), -1};
    for (size_t g = 0; g < sequence.size(); ++g) {
      if (sequence[g].kind == GrayFrame::Kind::kBit && sequence[g].axis == frame.axis && sequence[g].inverse &&
          sequence[g].bit == frame.bit) {
        bit.inverse = static_cast<int>(g);
      }
    }
    bits.push_back(bit);
  }
  CodeMap result;
  result.projector_width = code.projector_width;
  result.projector_height = code.projector_height;
  const cv::Size image = frames[0].size();
  if (code.columns) result.u.create(image, CV_32FC1);
  if (code.rows) result.v.create(image, CV_32FC1);
  result.confidence.create(image, CV_32FC1);
  result.label.create(image, CV_8UC1);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      int white = -1;
      int black = -1;
      int high = 0;
      int low = kmax;
      for (size_t f = 0; f < sequence.size(); ++f) {
        const int value = at(static_cast<int>(f), x, y);
        if (sequence[f].kind == GrayFrame::Kind::kWhite) white = value;
        if (sequence[f].kind == GrayFrame::Kind::kBlack) black = value;
        if (sequence[f].kind == GrayFrame::Kind::kBit) {
          high = std::max(high, value);
          low = std::min(low, value);
        }
      }
      if (white < 0) {
        white = high;
        black = low;
      }
      int strong = kmax;
      bool uncertain = false;
      bool out_of_range = false;
      int block[2] = {0, 0};
      for (int a = 0; a < 2; ++a) {
        if (!(a == 0 ? code.columns : code.rows)) continue;
        unsigned gray = 0;
        unsigned weak = 0;
        for (const Bit& bit : bits) {
          if (bit.axis != a) continue;
          const int pattern = at(bit.pattern, x, y);
          const int inverse = bit.inverse >= 0 ? at(bit.inverse, x, y) : (white + black) / 2;
          const int margin = std::abs(pattern - inverse);
          if (pattern > inverse) gray |= 1u << bit.bit;
          if (margin < min_margin) {
            weak |= 1u << bit.bit;
          } else {
            strong = std::min(strong, margin);
          }
        }
        const unsigned b = GrayDecode(gray) >> code.lowest_bit;
        block[a] = static_cast<int>(b);
        // One weak bit is accepted when flipping it moves the block index by one (a stripe edge).
        bool ok = weak == 0;
        if (options.tolerate_edge_bit && weak != 0 && (weak & (weak - 1)) == 0) {
          const unsigned flipped = GrayDecode(gray ^ weak) >> code.lowest_bit;
          ok = flipped + 1 == b || b + 1 == flipped;
        }
        uncertain |= !ok;
        out_of_range |= static_cast<int>(b << code.lowest_bit) >= size[a];
      }
      CodeLabel label = CodeLabel::kValid;
      if (out_of_range) label = CodeLabel::kOutOfRange;
      if (uncertain) label = CodeLabel::kUncertainBit;
      if (white - black < min_contrast) label = CodeLabel::kLowContrast;
      if (white >= saturation) label = CodeLabel::kSaturated;
      const bool valid = label == CodeLabel::kValid;
      result.label.at<uint8_t>(y, x) = static_cast<uint8_t>(label);
      const float ratio = static_cast<float>(strong) * margin_scale / static_cast<float>(std::max(white - black, 1));
      result.confidence.at<float>(y, x) = valid ? std::min(ratio, 1.0f) : 0.0f;
      for (int a = 0; a < 2; ++a) {
        cv::Mat& map = a == 0 ? result.u : result.v;
        if (map.empty()) continue;
        const int start = block[a] << code.lowest_bit;
        const int end = std::min(start + (1 << code.lowest_bit) - 1, size[a] - 1);
        map.at<float>(y, x) = valid ? 0.5f * static_cast<float>(start + end) : std::numeric_limits<float>::quiet_NaN();
      }
    }
  }
  return result;
}

// Pixels where two maps differ (NaN equals NaN), over u, v, confidence and label.
int CountDifferences(const CodeMap& a, const CodeMap& b) {
  int differences = 0;
  for (int y = 0; y < a.label.rows; ++y) {
    for (int x = 0; x < a.label.cols; ++x) {
      bool same = a.label.at<uint8_t>(y, x) == b.label.at<uint8_t>(y, x) &&
                  a.confidence.at<float>(y, x) == b.confidence.at<float>(y, x);
      for (const auto map : {&CodeMap::u, &CodeMap::v}) {
        if ((a.*map).empty() != (b.*map).empty()) return -1;
        if ((a.*map).empty()) continue;
        const float p = (a.*map).at<float>(y, x);
        const float q = (b.*map).at<float>(y, x);
        same = same && (p == q || (std::isnan(p) && std::isnan(q)));
      }
      differences += same ? 0 : 1;
    }
  }
  return differences;
}

TEST(GrayDecodeTest, IntegerPassEqualsAPlainReferenceOnOddSizes) {
  // 301 x 229 camera pixels: three tiles of the fast path, the last one partial, rows of odd length. Stripes of
  // a 1024 x 768 projector decoded as a 520 x 600 one (the same bit counts), so that part of the image is out of
  // range; a dark patch (low contrast) and a bright one (saturated at saturation 0.8); 1 % noise and blur give
  // weak bits on stripe edges.
  struct Variant {
    std::string name;
    std::function<void(GrayCodeOptions*, GrayDecodeOptions*)> apply;
  };
  const std::vector<Variant> variants = {
      {"default", [](GrayCodeOptions*, GrayDecodeOptions*) {}},
      {"no inverses", [](GrayCodeOptions* c, GrayDecodeOptions*) { c->inverses = false; }},
      {"no white/black",
       [](GrayCodeOptions* c, GrayDecodeOptions*) { c->white_black = GrayCodeOptions::WhiteBlack::kNone; }},
      {"lowest bit 2, lsb first",
       [](GrayCodeOptions* c, GrayDecodeOptions*) {
         c->lowest_bit = 2;
         c->msb_first = false;
       }},
      {"strict edges", [](GrayCodeOptions*, GrayDecodeOptions* o) { o->tolerate_edge_bit = false; }},
      {"columns only, rows first",
       [](GrayCodeOptions* c, GrayDecodeOptions*) {
         c->rows = false;
         c->columns_first = false;
       }},
  };
#ifdef STRIA_SANITIZED_BUILD
  const std::vector<int> chosen = {0, 3, 4};  // the sanitizer pass: half the variants, every label still present
#else
  const std::vector<int> chosen = {0, 1, 2, 3, 4, 5};
#endif
  int checked_labels[8] = {};
  for (const int index : chosen) {
    const Variant& variant = variants[static_cast<size_t>(index)];
    for (const int bit_depth : {8, 16}) {
      GrayCodeOptions render = Projector(1024, 768);
      GrayDecodeOptions options;
      options.subpixel = false;
      options.saturation = 0.8;
      variant.apply(&render, &options);
      Scene scene;
      scene.width = 301;
      scene.height = 229;
      scene.supersampling = 2;
      scene.bit_depth = bit_depth;
      scene.gain_map = cv::Mat(scene.height, scene.width, CV_64FC1, cv::Scalar(1.0));
      scene.gain_map(cv::Rect(20, 30, 40, 25)).setTo(0.02);
      scene.gain_map(cv::Rect(150, 160, 30, 30)).setTo(1.3);
      const std::vector<cv::Mat> frames = RenderCaptures(render, scene);
      GrayCodeOptions code = render;
      code.projector_width = 520;
      code.projector_height = 600;
      const CodeMap fast = DecodeGray(code, frames, options);
      const CodeMap reference = ReferenceIntegerDecode(code, frames, options);
      const std::string what = variant.name + ", " + std::to_string(bit_depth) + " bit";
      EXPECT_EQ(CountDifferences(fast, reference), 0) << what;
      for (int y = 0; y < reference.label.rows; ++y) {
        for (int x = 0; x < reference.label.cols; ++x) ++checked_labels[reference.label.at<uint8_t>(y, x) & 7];
      }
    }
  }
  // The comparison covered every label.
  for (const CodeLabel label : {CodeLabel::kValid, CodeLabel::kLowContrast, CodeLabel::kUncertainBit,
                                CodeLabel::kOutOfRange, CodeLabel::kSaturated}) {
    EXPECT_GT(checked_labels[static_cast<int>(label)], 100) << "label " << static_cast<int>(label);
  }
}

// ---- Sub-pixel accuracy on realistic captures ----

TEST(GrayDecodeTest, SubpixelCoordinatesAreAccurateOnNoisyBlurredCaptures) {
  // Measured: 8 bit u 0.032 v 0.034, 16 bit the same; the integer codes 0.29 (see gray_decode.h).
  for (const int bit_depth : {8, 16}) {
    Scene scene;
    scene.bit_depth = bit_depth;
    const GrayCodeOptions code = Projector(1024, 768);
    const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
    const Metrics sub = Evaluate(DecodeGray(code, frames), scene);
    GrayDecodeOptions integer_options;
    integer_options.subpixel = false;
    const Metrics integer = Evaluate(DecodeGray(code, frames, integer_options), scene);
    RecordProperty("u_rms_" + std::to_string(bit_depth), std::to_string(sub.u_rms));
    RecordProperty("v_rms_" + std::to_string(bit_depth), std::to_string(sub.v_rms));
    EXPECT_LE(sub.u_rms, 0.1) << bit_depth << " bit";
    EXPECT_LE(sub.v_rms, 0.1) << bit_depth << " bit";
    EXPECT_LE(sub.gross_rate, 0.001) << bit_depth << " bit";
    EXPECT_GE(sub.coverage, 0.99) << bit_depth << " bit";
    // Integer codes are uniformly off by up to half a pixel: RMS near 1/sqrt(12).
    EXPECT_NEAR(integer.u_rms, 0.29, 0.03);
    EXPECT_NEAR(integer.v_rms, 0.29, 0.03);
    EXPECT_LE(integer.gross_rate, 0.001);
  }
}

TEST(GrayDecodeTest, EdgeBitToleranceKeepsPixelsOnStripeEdges) {
  Scene scene;
  const GrayCodeOptions code = Projector(1024, 768);
  const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
  GrayDecodeOptions strict;
  strict.tolerate_edge_bit = false;
  const Metrics tolerant = Evaluate(DecodeGray(code, frames), scene);
  const Metrics every_bit = Evaluate(DecodeGray(code, frames, strict), scene);
  // Strictly, a band along every stripe edge of both axes fails min_bit_margin (a few % of the pixels).
  EXPECT_LT(every_bit.coverage, 0.98);
  EXPECT_GE(tolerant.coverage, 0.99);
  EXPECT_LE(tolerant.gross_rate, 0.001);
  EXPECT_LE(every_bit.gross_rate, 0.001);
  EXPECT_LE(tolerant.u_rms, 0.1);
}

TEST(GrayDecodeTest, StripesAlongCameraRowsAreRefinedAlongColumns) {
  // Projector turned by 90 degrees: column codes change down the camera columns, row codes along the rows.
  Scene scene;
  scene.mapping.ux = 0.03;
  scene.mapping.uy = 0.8;
  scene.mapping.uxx = 0;
  scene.mapping.vx = 0.8;
  scene.mapping.vy = -0.03;
  scene.mapping.vyy = 0;
  scene.mapping.u0 = 200;
  scene.mapping.v0 = 250;
  const GrayCodeOptions code = Projector(1024, 768);
  const Metrics m = Evaluate(DecodeGray(code, RenderCaptures(code, scene)), scene);
  EXPECT_LE(m.u_rms, 0.1);
  EXPECT_LE(m.v_rms, 0.1);
  EXPECT_LE(m.gross_rate, 0.001);
  EXPECT_GE(m.coverage, 0.99);
}

TEST(GrayDecodeTest, ProjectorFinerThanCameraFallsBackWithoutGrossErrors) {
  // 1.6 projector pixels per camera pixel: neighbouring codes mostly jump by more than one, which are no edges.
  Scene scene;
  scene.mapping.ux *= 2;
  scene.mapping.uy *= 2;
  scene.mapping.vx *= 2;
  scene.mapping.vy *= 2;
  scene.mapping.u0 = 100;
  scene.mapping.v0 = 50;
  const GrayCodeOptions code = Projector(1024, 768);
  const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
  const Metrics m = Evaluate(DecodeGray(code, frames), scene);
  EXPECT_LE(m.gross_rate, 0.001);
  EXPECT_LE(m.u_rms, 0.35);  // at worst the block centres (0.29 for uniform error)
  EXPECT_LE(m.v_rms, 0.35);
  EXPECT_GE(m.coverage, 0.95);
}

TEST(GrayDecodeTest, LowestBitSubpixelUsesTheProjectedEdges) {
  // Blocks of 4 projector pixels (5 camera pixels): only every fourth boundary is an edge, still enough.
  Scene scene;
  GrayCodeOptions code = Projector(1024, 768);
  code.lowest_bit = 2;
  const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
  const Metrics sub = Evaluate(DecodeGray(code, frames), scene);
  GrayDecodeOptions integer_options;
  integer_options.subpixel = false;
  const Metrics integer = Evaluate(DecodeGray(code, frames, integer_options), scene);
  EXPECT_NEAR(integer.u_rms, 4 / std::sqrt(12.0), 0.1);  // uniform over a block of 4
  EXPECT_LE(sub.u_rms, 0.1);
  EXPECT_LE(sub.v_rms, 0.1);
  EXPECT_LE(sub.gross_rate, 0.001);
  EXPECT_GE(sub.coverage, 0.99);
}

TEST(GrayDecodeTest, DarkPixelsAreLowContrast) {
  Scene scene;
  scene.gain_map = cv::Mat(scene.height, scene.width, CV_64FC1, cv::Scalar(1.0));
  const cv::Rect shadow(100, 80, 120, 90);  // the projector does not reach it; ambient light still does
  scene.gain_map(shadow).setTo(0.0);
  const GrayCodeOptions code = Projector(1024, 768);
  const CodeMap codes = DecodeGray(code, RenderCaptures(code, scene));
  const cv::Rect inner(shadow.x + 3, shadow.y + 3, shadow.width - 6, shadow.height - 6);  // clear of the blur
  cv::Mat lit(scene.height, scene.width, CV_8UC1, cv::Scalar(1));
  lit(cv::Rect(shadow.x - 3, shadow.y - 3, shadow.width + 6, shadow.height + 6)).setTo(0);
  // With 1 % noise on white and black, white − black reaches the 4 % threshold at 2.8 sigma: a few shadow
  // pixels pass the contrast test, and then fail the bits.
  int decoded = 0, low_contrast = 0;
  for (int y = inner.y; y < inner.y + inner.height; ++y) {
    for (int x = inner.x; x < inner.x + inner.width; ++x) {
      const uint8_t label = codes.label.at<uint8_t>(y, x);
      decoded += label == kValid ? 1 : 0;
      if (label != static_cast<uint8_t>(CodeLabel::kLowContrast)) continue;
      ++low_contrast;
      EXPECT_TRUE(std::isnan(codes.u.at<float>(y, x)) && std::isnan(codes.v.at<float>(y, x)));
      EXPECT_EQ(codes.confidence.at<float>(y, x), 0.0f);
    }
  }
  EXPECT_EQ(decoded, 0);
  EXPECT_GE(low_contrast, inner.area() * 99 / 100);
  EXPECT_GE(Evaluate(codes, scene, lit).coverage, 0.99);
}

TEST(GrayDecodeTest, ClippedWhiteIsSaturated) {
  Scene scene;
  scene.gain_map = cv::Mat(scene.height, scene.width, CV_64FC1, cv::Scalar(1.0));
  const cv::Rect bright(250, 150, 100, 80);  // inside the 400 x 300 camera
  scene.gain_map(bright).setTo(2.0);  // white = 0.08 + 1.28 of full scale: clipped
  const GrayCodeOptions code = Projector(1024, 768);
  const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
  GrayDecodeOptions options;
  options.saturation = 0.98;
  const CodeMap codes = DecodeGray(code, frames, options);
  const CodeMap unchecked = DecodeGray(code, frames);  // saturation 1.0: off
  const uint8_t saturated = static_cast<uint8_t>(CodeLabel::kSaturated);
  int wrong = 0, inside = 0, flagged_outside = 0, flagged_unchecked = 0;
  for (int y = 0; y < scene.height; ++y) {
    for (int x = 0; x < scene.width; ++x) {
      const bool in = bright.contains(cv::Point(x, y));
      const bool deep = cv::Rect(bright.x + 3, bright.y + 3, bright.width - 6, bright.height - 6).contains(cv::Point(x, y));
      const bool far = !cv::Rect(bright.x - 3, bright.y - 3, bright.width + 6, bright.height + 6).contains(cv::Point(x, y));
      const bool is_saturated = codes.label.at<uint8_t>(y, x) == saturated;
      if (deep) {
        ++inside;
        wrong += is_saturated && std::isnan(codes.u.at<float>(y, x)) ? 0 : 1;
      }
      if (far && !in) flagged_outside += is_saturated ? 1 : 0;
      flagged_unchecked += unchecked.label.at<uint8_t>(y, x) == saturated ? 1 : 0;
    }
  }
  EXPECT_GT(inside, 5000);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(flagged_outside, 0);
  EXPECT_EQ(flagged_unchecked, 0);
}

// Global light that follows the coarse patterns, like an interreflection from a wall nearing the right of the
// image: each camera pixel receives strength · x / width times the projector image, blurred by a 12 px Gaussian,
// at the projector position 160 columns right of the one it sees directly. Fine stripes average out to half;
// coarse ones give all or nothing, and disagree with the direct light wherever the two positions lie on
// different sides of a coarse stripe.
cv::Mat ReflectedGlobalLight(const cv::Mat& projector, const Scene& scene, double strength) {
  constexpr int kShift = 160;
  constexpr double kSigma = 12;
  cv::Mat blurred;
  cv::GaussianBlur(projector, blurred, cv::Size(), kSigma, kSigma, cv::BORDER_REFLECT);
  cv::Mat light(scene.height, scene.width, CV_64FC1);
  for (int y = 0; y < scene.height; ++y) {
    for (int x = 0; x < scene.width; ++x) {
      const int u = std::clamp(static_cast<int>(std::lround(scene.mapping.U(x, y))) + kShift, 0, projector.cols - 1);
      const int v = std::clamp(static_cast<int>(std::lround(scene.mapping.V(x, y))), 0, projector.rows - 1);
      light.at<double>(y, x) = strength * x / scene.width * blurred.at<uint8_t>(v, u) / 255.0;
    }
  }
  return light;
}

TEST(GrayDecodeTest, RobustBitsRejectWhatGlobalLightFlips) {
  // Direct light 0.3 of full scale, ambient 0.1, global up to 0.6: stronger than the direct light over the
  // right part of the image, where the plain pattern > inverse decision flips. Measured: plain 48 % gross
  // errors, robust 0.01 % at 30 % coverage.
  Scene scene;
  scene.gain = 0.3;
  scene.ambient = 0.1;
  scene.global = [&scene](const cv::Mat& projector) { return ReflectedGlobalLight(projector, scene, 0.6); };
  const GrayCodeOptions code = Projector(1024, 768);
  const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
  const Metrics plain = Evaluate(DecodeGray(code, frames), scene);
  GrayDecodeOptions robust_options;
  robust_options.robust_bits = true;
  const Metrics robust = Evaluate(DecodeGray(code, frames, robust_options), scene);
  RecordProperty("plain_gross", std::to_string(plain.gross_rate));
  RecordProperty("robust_gross", std::to_string(robust.gross_rate));
  RecordProperty("robust_coverage", std::to_string(robust.coverage));
  EXPECT_GT(plain.gross_rate, 0.3);  // the failure the robust rule exists for
  EXPECT_LT(robust.gross_rate, 0.001);
  EXPECT_LT(robust.gross_rate, plain.gross_rate / 100);
  EXPECT_GT(robust.coverage, 0.2);  // it still decodes where the bits are clear

  // Without global light the robust rule changes nothing that matters.
  const Scene clean;
  const std::vector<cv::Mat> clean_frames = RenderCaptures(code, clean);
  const Metrics robust_clean = Evaluate(DecodeGray(code, clean_frames, robust_options), clean);
  EXPECT_GE(robust_clean.coverage, 0.99);
  EXPECT_LE(robust_clean.gross_rate, 0.001);
  EXPECT_LE(robust_clean.u_rms, 0.1);
}

TEST(GrayDecodeTest, AgreesWithOpenCvWhereBothDecode) {
  const int width = 1024, height = 768;
  const GrayCodeOptions code = OpenCvGrayCodeOrder(width, height);
  Scene scene;
  scene.noise = 0;
  const std::vector<cv::Mat> frames = RenderCaptures(code, scene);
  cv::structured_light::GrayCodePattern::Params params;
  params.width = width;
  params.height = height;
  const cv::Ptr<cv::structured_light::GrayCodePattern> opencv = cv::structured_light::GrayCodePattern::create(params);
  ASSERT_EQ(opencv->getNumberOfPatternImages() + 2, frames.size());
  constexpr int kWhiteThreshold = 5;  // OpenCV: |pattern − inverse| below this is an error
  opencv->setWhiteThreshold(kWhiteThreshold);
  const std::vector<cv::Mat> patterns(frames.begin(), frames.end() - 2);  // OpenCV's order ends in white, black
  GrayDecodeOptions options;
  options.subpixel = false;
  options.min_bit_margin = kWhiteThreshold / 255.0;
  options.min_contrast = 0;
  const CodeMap codes = DecodeGray(code, frames, options);
  int both = 0, differ = 0;
  for (int y = 0; y < scene.height; ++y) {
    for (int x = 0; x < scene.width; ++x) {
      cv::Point projector_pixel;
      const bool opencv_error = opencv->getProjPixel(patterns, x, y, projector_pixel);
      if (opencv_error || codes.label.at<uint8_t>(y, x) != kValid) continue;
      ++both;
      differ += codes.u.at<float>(y, x) == static_cast<float>(projector_pixel.x) &&
                        codes.v.at<float>(y, x) == static_cast<float>(projector_pixel.y)
                    ? 0
                    : 1;
    }
  }
  EXPECT_GT(both, scene.width * scene.height * 8 / 10);
  EXPECT_EQ(differ, 0);
}

TEST(GrayDecodeTest, DecodesIntoReusedMaps) {
  const GrayCodeOptions code = Projector(640, 480);
  const std::vector<cv::Mat> frames = IdentityCaptures(code);
  CodeMap codes;
  DecodeGray(code, frames, GrayDecodeOptions(), &codes);
  const uchar* u_data = codes.u.data;
  codes.u.setTo(-1.0f);
  DecodeGray(code, frames, GrayDecodeOptions(), &codes);
  EXPECT_EQ(codes.u.data, u_data);
  ExpectIdentity(codes, code, "reused");
  GrayCodeOptions columns_only = code;
  columns_only.rows = false;
  DecodeGray(columns_only, IdentityCaptures(columns_only), GrayDecodeOptions(), &codes);
  ExpectIdentity(codes, columns_only, "columns only, reused");
  for (const int threads : {1, 2, 3}) {
    GrayDecodeOptions options;
    options.threads = threads;
    ExpectIdentity(DecodeGray(code, frames, options), code, std::to_string(threads) + " threads");
  }
}

TEST(GrayDecodeTest, OptionChecksNameTheField) {
  const auto violation = [](const std::function<void(GrayDecodeOptions*)>& change) {
    GrayDecodeOptions options;
    change(&options);
    return options.Check();
  };
  EXPECT_EQ(GrayDecodeOptions().Check(), "");
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->min_contrast = -0.1; }), HasSubstr("min_contrast"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->min_contrast = 1.0; }), HasSubstr("min_contrast"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->min_bit_margin = -1; }), HasSubstr("min_bit_margin"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->min_bit_margin = NAN; }), HasSubstr("min_bit_margin"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->saturation = 0; }), HasSubstr("saturation"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->saturation = 1.5; }), HasSubstr("saturation"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->subpixel_smoothing = -1; }), HasSubstr("subpixel_smoothing"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->subpixel_smoothing = 9; }), HasSubstr("subpixel_smoothing"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->robust_high_frequency_bits = 0; }),
              HasSubstr("robust_high_frequency_bits"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->projector_black_level = 1; }),
              HasSubstr("projector_black_level"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->min_direct = -0.5; }), HasSubstr("min_direct"));
  EXPECT_THAT(violation([](GrayDecodeOptions* o) { o->threads = -2; }), HasSubstr("threads"));

  const GrayCodeOptions code = Projector(64, 32);
  const std::vector<cv::Mat> frames = IdentityCaptures(code);
  GrayDecodeOptions bad;
  bad.min_contrast = 2;
  try {
    DecodeGray(code, frames, bad);
    ADD_FAILURE() << "no InputError";
  } catch (const InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("GrayDecodeOptions"));
    EXPECT_THAT(e.what(), HasSubstr("min_contrast"));
  }
  GrayCodeOptions no_inverses = code;
  no_inverses.inverses = false;
  GrayDecodeOptions robust;
  robust.robust_bits = true;
  EXPECT_THROW(DecodeGray(no_inverses, IdentityCaptures(no_inverses), robust), InputError);
  GrayCodeOptions bad_code = code;
  bad_code.projector_width = 0;
  EXPECT_THROW(DecodeGray(bad_code, frames), InputError);
}

TEST(GrayDecodeTest, MismatchedFramesAreCallerBugs) {
  const GrayCodeOptions code = Projector(64, 32);
  std::vector<cv::Mat> frames = IdentityCaptures(code);
  std::vector<cv::Mat> missing(frames.begin(), frames.end() - 1);
  EXPECT_THROW(DecodeGray(code, missing), InternalError);
  std::vector<cv::Mat> extra = frames;
  extra.push_back(frames[0]);
  EXPECT_THROW(DecodeGray(code, extra), InternalError);
  std::vector<cv::Mat> resized = frames;
  resized[5] = cv::Mat(33, 64, CV_8UC1, cv::Scalar(0));
  EXPECT_THROW(DecodeGray(code, resized), InternalError);
  std::vector<cv::Mat> mixed = frames;
  frames[3].convertTo(mixed[3], CV_16UC1);
  EXPECT_THROW(DecodeGray(code, mixed), InternalError);
  std::vector<cv::Mat> floats(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) frames[i].convertTo(floats[i], CV_32FC1);
  EXPECT_THROW(DecodeGray(code, floats), InternalError);
  std::vector<cv::Mat> empty(frames.size());
  EXPECT_THROW(DecodeGray(code, empty), InternalError);
  EXPECT_THROW(DecodeGray(code, frames, GrayDecodeOptions(), nullptr), InternalError);
}

// ---- Against the simulated rig's ground truth ----

struct SimMetrics {
  double coverage = 0, u_rms = 0, v_rms = 0, gross_rate = 0;
};

// As docs/conventions.md: RMS over decoded, truly lit pixels; gross over decoded pixels (decoded background
// counts as gross); coverage over truly lit pixels.
SimMetrics EvaluateAgainstTruth(const CodeMap& codes, const GroundTruth& truth) {
  SimMetrics m;
  int64_t lit = 0, decoded = 0, decoded_lit = 0, gross = 0;
  double su = 0, sv = 0;
  for (int y = 0; y < truth.label.rows; ++y) {
    for (int x = 0; x < truth.label.cols; ++x) {
      const bool is_lit = truth.label.at<uint8_t>(y, x) == static_cast<uint8_t>(TruthLabel::kLit);
      lit += is_lit ? 1 : 0;
      if (codes.label.at<uint8_t>(y, x) != kValid) continue;
      ++decoded;
      const double tu = truth.u.at<float>(y, x), tv = truth.v.at<float>(y, x);
      if (!std::isfinite(tu) || !std::isfinite(tv)) {
        ++gross;
        continue;
      }
      const double eu = static_cast<double>(codes.u.at<float>(y, x)) - tu;
      const double ev = static_cast<double>(codes.v.at<float>(y, x)) - tv;
      gross += std::abs(eu) > 1 || std::abs(ev) > 1 ? 1 : 0;
      if (!is_lit) continue;
      ++decoded_lit;
      su += eu * eu;
      sv += ev * ev;
    }
  }
  m.coverage = static_cast<double>(decoded_lit) / std::max<int64_t>(lit, 1);
  m.u_rms = std::sqrt(su / std::max<int64_t>(decoded_lit, 1));
  m.v_rms = std::sqrt(sv / std::max<int64_t>(decoded_lit, 1));
  m.gross_rate = static_cast<double>(gross) / std::max<int64_t>(decoded, 1);
  return m;
}

TEST(GrayDecodeSimTest, PlaneMatchesSimulatedTruth) {
  // The rig's defaults (noise 1 %, ambient 10 %, projector defocus 0.6 px, 2x2 rays a pixel), at half size:
  // 640x512 camera, 512x384 projector. Measured: coverage 1.000, u RMS 0.013, v RMS 0.017, no gross errors.
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.5);
  const SimRig sim(options);
  GrayCodeOptions code;
  code.projector_width = options.rig.projector.width;
  code.projector_height = options.rig.projector.height;
  std::vector<cv::Mat> frames;
  for (const GrayFrame& frame : GrayCodeFrames(code)) {
    frames.push_back(sim.Render(RenderGrayFrame(code, frame), static_cast<int>(frames.size())));
  }
  for (const bool subpixel : {true, false}) {
    GrayDecodeOptions decode;
    decode.subpixel = subpixel;
    const SimMetrics m = EvaluateAgainstTruth(DecodeGray(code, frames, decode), sim.truth());
    const char* what = subpixel ? "subpixel" : "integer";
    EXPECT_GE(m.coverage, 0.99) << what;
    EXPECT_LE(m.gross_rate, 0.001) << what;
    EXPECT_LE(m.u_rms, subpixel ? 0.1 : 0.35) << what;
    EXPECT_LE(m.v_rms, subpixel ? 0.1 : 0.35) << what;
  }
}

}  // namespace
}  // namespace stria
