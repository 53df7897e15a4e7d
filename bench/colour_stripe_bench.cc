// One-shot colour stripes on a 1920x1200 camera: DecodeColourStripes (k 5, n 3, 8 px stripes on the default
// 1024x768 simulated projector, 3 DP passes) followed by TriangulateColourEdges, on a simulated sphere before a
// wall (8-bit BGR). Throughput is in camera pixels per second (items = W·H; MPix/s = items/s / 1e6).
// Counters, all measured in this binary with the same OpenMP thread count:
//   roofline_ratio  decode+triangulate throughput / throughput of a plain read (max) of the frame's bytes
//   decode_ms, triangulate_ms  the two stages' mean times
//   labelled_edges  edges with a label (per frame)
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "decode/colour_stripe_decode.h"
#include "pattern/colour_stripes.h"
#include "sim/sim_rig.h"
#include "triangulate/colour_edges.h"

namespace stria {
namespace {

constexpr int kCameraWidth = 1920;
constexpr int kCameraHeight = 1200;
constexpr ptrdiff_t kPlainReadChunk = 1 << 16;
constexpr int kPlainReadRepeats = 20;

struct Capture {
  RigCalibration rig;
  ColourStripeOptions pattern;
  cv::Mat frame;
};

const Capture& GetCapture() {
  static const Capture capture = [] {
    Capture c;
    SimRigOptions options;
    options.rig.camera.width = kCameraWidth;
    options.rig.camera.height = kCameraHeight;
    options.rig.camera.fx = options.rig.camera.fy = 2700;  // the default field of view, at 1920 columns
    options.rig.camera.cx = (kCameraWidth - 1) / 2.0;
    options.rig.camera.cy = (kCameraHeight - 1) / 2.0;
    options.scene.name = "sphere";
    options.photometry.supersampling = 1;
    c.rig = options.rig;
    c.pattern.projector_width = options.rig.projector.width;
    c.pattern.projector_height = options.rig.projector.height;
    const SimRig sim(options);
    c.frame = sim.Render(RenderColourStripeFrame(c.pattern, 0), 0);
    return c;
  }();
  return capture;
}

template <typename F>
double Seconds(F&& f) {
  const auto start = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

uint8_t PlainRead(const cv::Mat& frame) {
  const ptrdiff_t bytes = static_cast<ptrdiff_t>(frame.total() * frame.elemSize());
  const ptrdiff_t chunks = (bytes + kPlainReadChunk - 1) / kPlainReadChunk;
  uint8_t result = 0;
#pragma omp parallel for schedule(static) reduction(max : result)
  for (ptrdiff_t c = 0; c < chunks; ++c) {
    const uint8_t* p = frame.ptr<uint8_t>() + c * kPlainReadChunk;
    const ptrdiff_t n = std::min(kPlainReadChunk, bytes - c * kPlainReadChunk);
    uint8_t m = 0;
    for (ptrdiff_t i = 0; i < n; ++i) m = std::max(m, p[i]);
    result = std::max(result, m);
  }
  return result;
}

double PlainReadSeconds() {
  static const double seconds = [] {
    const Capture& capture = GetCapture();
    benchmark::DoNotOptimize(PlainRead(capture.frame));
    double total = 0;
    for (int i = 0; i < kPlainReadRepeats; ++i) {
      total += Seconds([&] { benchmark::DoNotOptimize(PlainRead(capture.frame)); });
    }
    return total / kPlainReadRepeats;
  }();
  return seconds;
}

void BM_PlainRead(benchmark::State& state) {
  const Capture& capture = GetCapture();
  for (auto _ : state) benchmark::DoNotOptimize(PlainRead(capture.frame));
  state.SetItemsProcessed(state.iterations() * kCameraWidth * kCameraHeight);
  state.counters["threads"] = omp_get_max_threads();
}

void BM_DecodeTriangulate(benchmark::State& state) {
  const Capture& capture = GetCapture();
  const double plain = PlainReadSeconds();
  double decode = 0, triangulate = 0;
  int labelled = 0;
  for (auto _ : state) {
    ColourStripeDecodeResult decoded;
    decode += Seconds([&] { decoded = DecodeColourStripes(capture.pattern, capture.frame); });
    triangulate += Seconds([&] {
      const DepthResult depth = TriangulateColourEdges(capture.rig, decoded);
      benchmark::DoNotOptimize(depth.depth.data);
    });
    labelled = decoded.num_labelled;
  }
  const double iterations = static_cast<double>(state.iterations());
  const double mean = (decode + triangulate) / iterations;
  state.SetItemsProcessed(state.iterations() * kCameraWidth * kCameraHeight);
  state.counters["roofline_ratio"] = plain / mean;
  state.counters["decode_ms"] = 1e3 * decode / iterations;
  state.counters["triangulate_ms"] = 1e3 * triangulate / iterations;
  state.counters["plain_read_ms"] = plain * 1e3;
  state.counters["labelled_edges"] = labelled;
  state.counters["threads"] = omp_get_max_threads();
}

BENCHMARK(BM_PlainRead)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DecodeTriangulate)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace stria

BENCHMARK_MAIN();
