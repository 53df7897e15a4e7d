// The simulated rig at full size (camera 1280x1024, projector 1024x768, DefaultSimCalibration), on the bunny
// scene (Debian glmark2-data's 69 666-triangle bunny before a backdrop), one ray per pixel:
//   BM_ConstructBunny  SimRig's constructor: scene build (mesh read, BVH), every camera ray and its shadow ray.
//                      items = camera rays.
//   BM_RenderFrame     one SimRig::Render of a Gray-code stripe pattern (projector blur, bilinear lookup, noise,
//                      8-bit quantisation); items = camera pixels. Counter roofline_ratio: render throughput /
//                      throughput of a plain copy of the same number of bytes as the rig's per-ray samples.
// Counters: rays_per_s or pixels_per_s, peak_rss_mb (getrusage, MiB). The bunny missing skips with an error.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "pattern/gray_code.h"
#include "sim/sim_rig.h"

namespace stria {
namespace {

constexpr const char* kBunnyPath = "/usr/share/glmark2/models/bunny.obj";
constexpr double kMiB = 1024.0 * 1024.0;
constexpr int kStripeBit = 5;  // stripes 32 projector pixels wide
constexpr size_t kBytesPerSample = 4 * sizeof(float);  // SimRig's per-ray record

SimRigOptions BunnyOptions() {
  SimRigOptions options;
  options.scene.name = "bunny";
  options.photometry.supersampling = 1;
  return options;
}

double PeakRssMiB() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) * 1024.0 / kMiB;  // ru_maxrss is in KiB on Linux
}

// Seconds per copy of `bytes` (memcpy between two buffers touched beforehand), best of a few.
double PlainCopySeconds(size_t bytes) {
  std::vector<char> from(bytes, 1), to(bytes, 0);
  double best = 1e30;
  for (int repeat = 0; repeat < 5; ++repeat) {
    const auto start = std::chrono::steady_clock::now();
    std::memcpy(to.data(), from.data(), bytes);
    benchmark::DoNotOptimize(to.data());
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return best;
}

void BM_ConstructBunny(benchmark::State& state) {
  if (!std::filesystem::exists(kBunnyPath)) {
    state.SkipWithError("bunny.obj missing: apt-get install glmark2-data");
    return;
  }
  const SimRigOptions options = BunnyOptions();
  const int64_t rays = static_cast<int64_t>(options.rig.camera.width) * options.rig.camera.height;
  for (auto _ : state) {
    const SimRig rig(options);
    benchmark::DoNotOptimize(rig.truth().depth.data);
  }
  state.SetItemsProcessed(state.iterations() * rays);
  state.counters["rays_per_s"] =
      benchmark::Counter(static_cast<double>(rays), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["peak_rss_mb"] = PeakRssMiB();
}

void BM_RenderFrame(benchmark::State& state) {
  if (!std::filesystem::exists(kBunnyPath)) {
    state.SkipWithError("bunny.obj missing: apt-get install glmark2-data");
    return;
  }
  const SimRigOptions options = BunnyOptions();
  const SimRig rig(options);
  GrayCodeOptions code;
  code.projector_width = options.rig.projector.width;
  code.projector_height = options.rig.projector.height;
  GrayFrame frame;
  frame.kind = GrayFrame::Kind::kBit;
  frame.bit = kStripeBit;
  const cv::Mat pattern = RenderGrayFrame(code, frame);
  const int64_t pixels = static_cast<int64_t>(options.rig.camera.width) * options.rig.camera.height;
  int frame_index = 0;
  double seconds = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    const cv::Mat image = rig.Render(pattern, frame_index++);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    benchmark::DoNotOptimize(image.data);
  }
  state.SetItemsProcessed(state.iterations() * pixels);
  state.counters["pixels_per_s"] =
      benchmark::Counter(static_cast<double>(pixels), benchmark::Counter::kIsIterationInvariantRate);
  const double copy_seconds = PlainCopySeconds(static_cast<size_t>(pixels) * kBytesPerSample);
  state.counters["roofline_ratio"] = copy_seconds / (seconds / static_cast<double>(state.iterations()));
  state.counters["peak_rss_mb"] = PeakRssMiB();
}

BENCHMARK(BM_ConstructBunny)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace stria

BENCHMARK_MAIN();
