// DecodeGray on a 1920x1200 camera, projector 1920x1080, columns and rows with inverses, white and black last
// (OpenCV's order): 22 bits, 46 frames, 8 bit. Throughput is in pixel-patterns per second (items = W·H·frames).
// Counters, all measured in this binary with the same OpenMP thread count:
//   roofline_ratio  decode throughput / throughput of a plain read (max) of the same frames' bytes, the best of
//                   20 reads (on the project's VM the read varies up to 28 % from one process to the next:
//                   quote the spread over several runs)
//   opencv_speedup  time of cv::structured_light::GrayCodePattern::getProjPixel over every pixel / decode time
//   peak_rss_mb     peak resident memory of the process (getrusage), MiB
//   input_mb        bytes of the input frames, MiB
#include <sys/resource.h>

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>
#include <opencv2/structured_light.hpp>

#include "decode/gray_decode.h"
#include "pattern/gray_code.h"

namespace stria {
namespace {

constexpr int kCameraWidth = 1920;
constexpr int kCameraHeight = 1200;
constexpr int kProjectorWidth = 1920;
constexpr int kProjectorHeight = 1080;
constexpr int kPlainReadRepeats = 20;
constexpr ptrdiff_t kPlainReadChunk = 1 << 16;  // bytes per frame per task
constexpr double kMiB = 1024.0 * 1024.0;

struct Captures {
  GrayCodeOptions code;
  std::vector<cv::Mat> frames;
  double bytes = 0;
};

// A tilted plane-like view: the projector fills most of the image, the corners are dark (no projector light),
// 2x2 samples a pixel, gain 0.6, ambient 0.08, noise of a few levels (a hash of pixel and frame: deterministic
// whatever the thread count). Generated row by row, so that the peak memory is the frames' own.
Captures MakeCaptures() {
  Captures captures;
  captures.code = OpenCvGrayCodeOrder(kProjectorWidth, kProjectorHeight);
  constexpr int kSamples = 2;
  int frame_index = 0;
  for (const GrayFrame& frame : GrayCodeFrames(captures.code)) {
    const cv::Mat projector = RenderGrayFrame(captures.code, frame);
    const uint8_t* lit = projector.ptr<uint8_t>();
    cv::Mat image(kCameraHeight, kCameraWidth, CV_8UC1);
#pragma omp parallel for schedule(static)
    for (int y = 0; y < kCameraHeight; ++y) {
      uint8_t* out = image.ptr<uint8_t>(y);
      for (int x = 0; x < kCameraWidth; ++x) {
        int sum = 0;
        for (int s = 0; s < kSamples * kSamples; ++s) {
          const double sx = x - 0.25 + 0.5 * (s % kSamples);
          const double sy = y - 0.25 + 0.5 * (s / kSamples);
          const double u = 60 + 0.9 * sx + 0.03 * sy + 1e-5 * (sx - 960) * (sx - 960);
          const double v = 30 - 0.02 * sx + 0.85 * sy;
          const int pu = static_cast<int>(std::floor(u + 0.5));
          const int pv = static_cast<int>(std::floor(v + 0.5));
          const bool inside = pu >= 0 && pu < kProjectorWidth && pv >= 0 && pv < kProjectorHeight &&
                              (sx - 960) * (sx - 960) + (sy - 600) * (sy - 600) < 1000.0 * 1000.0;
          sum += inside ? lit[pv * kProjectorWidth + pu] : 0;
        }
        uint32_t hash = static_cast<uint32_t>((y * kCameraWidth + x) * 64 + frame_index) * 2654435761u;
        hash ^= hash >> 15;
        const int noise = static_cast<int>(hash >> 29) - 4;  // -4..3
        const int value = 20 + (sum * 150) / (255 * kSamples * kSamples) + noise / 2;
        out[x] = static_cast<uint8_t>(std::clamp(value, 0, 255));
      }
    }
    captures.frames.push_back(image);
    captures.bytes += static_cast<double>(image.total());
    ++frame_index;
  }
  return captures;
}

const Captures& GetCaptures() {
  static const Captures captures = MakeCaptures();
  return captures;
}

template <typename F>
double Seconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default"))) uint8_t MaxOf(const uint8_t* p,
                                                                                            ptrdiff_t n) {
  uint8_t m = 0;
  for (ptrdiff_t i = 0; i < n; ++i) m = std::max(m, p[i]);
  return m;
}

// Reads every byte of every frame once, in chunks spread over the OpenMP threads.
uint8_t PlainRead(const std::vector<cv::Mat>& frames) {
  const ptrdiff_t bytes = static_cast<ptrdiff_t>(frames[0].total());
  const ptrdiff_t chunks = (bytes + kPlainReadChunk - 1) / kPlainReadChunk;
  uint8_t result = 0;
#pragma omp parallel for schedule(static) reduction(max : result)
  for (ptrdiff_t c = 0; c < chunks; ++c) {
    const ptrdiff_t begin = c * kPlainReadChunk;
    const ptrdiff_t n = std::min(kPlainReadChunk, bytes - begin);
    for (const cv::Mat& frame : frames) result = std::max(result, MaxOf(frame.ptr<uint8_t>() + begin, n));
  }
  return result;
}

double PlainReadSeconds() {
  static const double seconds = [] {
    const Captures& captures = GetCaptures();
    benchmark::DoNotOptimize(PlainRead(captures.frames));
    double best = std::numeric_limits<double>::infinity();
    for (int i = 0; i < kPlainReadRepeats; ++i) {
      best = std::min(best, Seconds([&] { benchmark::DoNotOptimize(PlainRead(captures.frames)); }));
    }
    return best;
  }();
  return seconds;
}

// OpenCV's per-pixel decoder over every camera pixel (rows spread over the same OpenMP threads).
double OpenCvSeconds() {
  static const double seconds = [] {
    const Captures& captures = GetCaptures();
    cv::structured_light::GrayCodePattern::Params params;
    params.width = kProjectorWidth;
    params.height = kProjectorHeight;
    const cv::Ptr<cv::structured_light::GrayCodePattern> pattern =
        cv::structured_light::GrayCodePattern::create(params);
    pattern->setWhiteThreshold(3);
    pattern->setBlackThreshold(10);
    const std::vector<cv::Mat> pattern_images(captures.frames.begin(), captures.frames.end() - 2);
    int64_t decoded = 0;
    const double time = Seconds([&] {
#pragma omp parallel for schedule(dynamic, 8) reduction(+ : decoded)
      for (int y = 0; y < kCameraHeight; ++y) {
        for (int x = 0; x < kCameraWidth; ++x) {
          cv::Point p;
          decoded += pattern->getProjPixel(pattern_images, x, y, p) ? 0 : 1;
        }
      }
    });
    benchmark::DoNotOptimize(decoded);
    return time;
  }();
  return seconds;
}

void BM_PlainRead(benchmark::State& state) {
  const Captures& captures = GetCaptures();
  for (auto _ : state) benchmark::DoNotOptimize(PlainRead(captures.frames));
  state.SetItemsProcessed(state.iterations() * kCameraWidth * kCameraHeight *
                          static_cast<int64_t>(captures.frames.size()));
  state.counters["threads"] = omp_get_max_threads();
}

void BM_DecodeGray(benchmark::State& state) {
  const Captures& captures = GetCaptures();
  GrayDecodeOptions options;
  options.subpixel = state.range(0) != 0;
  const double plain = PlainReadSeconds();
  const double opencv = OpenCvSeconds();
  double total = 0;
  int valid = 0;
  for (auto _ : state) {
    total += Seconds([&] {
      const CodeMap codes = DecodeGray(captures.code, captures.frames, options);
      valid = codes.NumValid();
      benchmark::DoNotOptimize(codes.u.data);
    });
  }
  const double mean = total / static_cast<double>(state.iterations());
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.SetItemsProcessed(state.iterations() * kCameraWidth * kCameraHeight *
                          static_cast<int64_t>(captures.frames.size()));
  state.counters["roofline_ratio"] = plain / mean;
  state.counters["opencv_speedup"] = opencv / mean;
  state.counters["peak_rss_mb"] = static_cast<double>(usage.ru_maxrss) / 1024.0;
  state.counters["input_mb"] = captures.bytes / kMiB;
  state.counters["threads"] = omp_get_max_threads();
  state.counters["valid_fraction"] = static_cast<double>(valid) / (kCameraWidth * kCameraHeight);
  state.counters["opencv_s"] = opencv;
  state.counters["plain_read_ms"] = plain * 1e3;
}

BENCHMARK(BM_PlainRead)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DecodeGray)->ArgName("subpixel")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace stria

BENCHMARK_MAIN();
