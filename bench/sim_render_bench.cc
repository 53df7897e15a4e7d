// The simulated rig at full size (camera 1280x1024, projector 1024x768, DefaultSimCalibration), on the bunny
// scene (Debian glmark2-data's 69 666-triangle bunny before a backdrop), one ray per pixel:
//   BM_ConstructBunny  SimRig's constructor: scene build (mesh read, BVH), every camera ray and its shadow ray.
//                      items = camera rays.
//   BM_RenderFrame     one SimRig::Render of a Gray-code stripe pattern (projector blur, bilinear lookup, noise,
//                      8-bit quantisation); items = camera pixels. Counter roofline_ratio: render throughput /
//                      throughput of a plain copy of the same number of bytes as the rig's per-ray samples.
//   BM_ConstructBoard  SimRig's constructor on the 9x7 board of 20 mm squares, its centre at 500 mm on the optical
//                      axis, turned 30 deg about x and 20 deg about y, at supersampling 2: 4 rays a pixel and 8 x 8
//                      at the squares' edges (the edge pass). Counter vs_uniform_8x8: its time / the time of the
//                      same board at supersampling 8 (64 rays in every pixel), measured in the same run.
// Counters: rays_per_s or pixels_per_s, peak_rss_mb (getrusage, MiB). The bunny missing skips with an error.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <memory>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "geometry/rigid3.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"

namespace stria {
namespace {

constexpr const char* kBunnyPath = "/usr/share/glmark2/models/bunny.obj";
constexpr double kMiB = 1024.0 * 1024.0;
constexpr double kPi = 3.14159265358979323846;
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

SimRigOptions BoardOptions(int supersampling) {
  SimRigOptions options;
  options.scene.name = "board";
  options.scene.board_cols = 9;
  options.scene.board_rows = 7;
  options.scene.board_square_mm = 20;
  // Centred on the optical axis at 500 mm, turned about its centre.
  const Eigen::Matrix3d rotation = (Eigen::AngleAxisd(30 * kPi / 180, Eigen::Vector3d::UnitX()) *
                                    Eigen::AngleAxisd(20 * kPi / 180, Eigen::Vector3d::UnitY()))
                                       .toRotationMatrix();
  const Eigen::Vector3d centre_in_board(4 * 20.0, 3 * 20.0, 0);
  options.scene.camera_from_board = Rigid3d(rotation, Eigen::Vector3d(0, 0, 500) - rotation * centre_in_board);
  options.photometry.supersampling = supersampling;
  return options;
}

// Seconds of one SimRig construction with `options`, best of `repeats`.
double ConstructSeconds(const SimRigOptions& options, int repeats) {
  double best = 1e30;
  for (int repeat = 0; repeat < repeats; ++repeat) {
    const auto start = std::chrono::steady_clock::now();
    const SimRig rig(options);
    benchmark::DoNotOptimize(rig.truth().depth.data);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  }
  return best;
}

void BM_ConstructBoard(benchmark::State& state) {
  const SimRigOptions options = BoardOptions(2);
  double seconds = 0;
  for (auto _ : state) seconds += ConstructSeconds(options, 1);
  const double uniform_seconds = ConstructSeconds(BoardOptions(8), 2);
  state.counters["vs_uniform_8x8"] = seconds / static_cast<double>(state.iterations()) / uniform_seconds;
  state.counters["peak_rss_mb"] = PeakRssMiB();
}

BENCHMARK(BM_ConstructBunny)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ConstructBoard)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace stria

BENCHMARK_MAIN();
