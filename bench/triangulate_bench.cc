// Triangulation throughput for a 1920x1200 camera with every pixel decoded, per method, with a same-run
// reference: a plain multi-threaded streaming pass over the same maps that reads the inputs Triangulate reads (u, v and
// confidence floats; u and confidence for the column plane) and writes, into freshly allocated maps as Triangulate
// does, the outputs it writes (points, depth, gap and confidence floats). Counters: items_per_second (points/s),
// roofline_ratio = triangulation throughput / streaming-pass throughput, reference_ms (the streaming pass's best
// time over the iterations). The camera ray table is built once outside the timing, as a scanning caller would
// (BM_CameraRayTable times it; Triangulate without a table keeps the last lens's table, CachedCameraRayTable).
//
//   triangulate_bench --benchmark_min_time=2
// The argument is the thread count (0 = all cores), the same for Triangulate and the streaming pass.
#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <thread>
#include <vector>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "decode/code_map.h"
#include "geometry/rigid3.h"
#include "triangulate/triangulate.h"

namespace stria {
namespace {

using Method = TriangulateOptions::Method;

constexpr int kCameraWidth = 1920;
constexpr int kCameraHeight = 1200;
constexpr double kPlaneDepthMm = 500;
constexpr double kNoiseSigmaPx = 0.2;  // decoding noise on u and v, so that the ray-ray refinement iterates as on
constexpr uint64_t kNoiseSeed = 7;     // real scans

RigCalibration BenchRig() {
  RigCalibration rig;
  rig.camera.width = kCameraWidth;
  rig.camera.height = kCameraHeight;
  rig.camera.fx = rig.camera.fy = 2400;
  rig.camera.cx = 959.5;
  rig.camera.cy = 599.5;
  rig.camera.dist = {-0.08, 0.12, 5e-4, -3e-4, 0};
  rig.projector.width = 1280;
  rig.projector.height = 800;
  rig.projector.fx = rig.projector.fy = 1200;
  rig.projector.cx = 639.5;
  rig.projector.cy = 399.5;
  rig.projector.dist = {-0.05, 0.08, -4e-4, 6e-4, 0};
  rig.projector_from_camera = LookAt(Eigen::Vector3d(200, 0, 0), Eigen::Vector3d(0, 0, kPlaneDepthMm));
  return rig;
}

// A tilted plane near 500 mm seen by every camera pixel, with its projector coordinates plus noise.
struct BenchData {
  RigCalibration rig = BenchRig();
  cv::Mat rays = CameraRayTable(rig.camera);
  CodeMap codes;

  BenchData() {
    const cv::Size size(kCameraWidth, kCameraHeight);
    codes.u.create(size, CV_32FC1);
    codes.v.create(size, CV_32FC1);
    codes.confidence = cv::Mat(size, CV_32FC1, cv::Scalar(0.9));
    codes.label = cv::Mat::zeros(size, CV_8UC1);
    codes.projector_width = rig.projector.width;
    codes.projector_height = rig.projector.height;
    const Eigen::Vector3d normal = Eigen::Vector3d(0.2, -0.1, -1).normalized();
    std::mt19937_64 rng(kNoiseSeed);
    std::normal_distribution<double> noise(0, kNoiseSigmaPx);
    for (int row = 0; row < size.height; ++row) {
      for (int col = 0; col < size.width; ++col) {
        const cv::Vec2f xy = rays.at<cv::Vec2f>(row, col);
        const Eigen::Vector3d ray(static_cast<double>(xy[0]), static_cast<double>(xy[1]), 1);
        const Eigen::Vector3d point = normal.dot(Eigen::Vector3d(0, 0, kPlaneDepthMm)) / normal.dot(ray) * ray;
        Eigen::Vector2d uv;
        rig.projector.Project(rig.projector_from_camera * point, &uv);
        codes.u.at<float>(row, col) = static_cast<float>(uv.x() + noise(rng));
        codes.v.at<float>(row, col) = static_cast<float>(uv.y() + noise(rng));
      }
    }
  }
};

const BenchData& Data() {
  static const BenchData data;
  return data;
}

// The streaming pass: the same input floats read and the same output floats written, rows split in `threads`
// contiguous bands.
DepthResult StreamingPass(const CodeMap& codes, bool read_v, int threads) {
  const cv::Size size = codes.u.size();
  DepthResult result;
  result.depth.create(size, CV_32FC1);
  result.points.create(size, CV_32FC3);
  result.gap.create(size, CV_32FC1);
  result.confidence.create(size, CV_32FC1);
  const auto band = [&](int first_row, int end_row) {
    for (int row = first_row; row < end_row; ++row) {
      const float* u = codes.u.ptr<float>(row);
      const float* v = read_v ? codes.v.ptr<float>(row) : u;
      const float* confidence = codes.confidence.ptr<float>(row);
      float* depth = result.depth.ptr<float>(row);
      cv::Vec3f* points = result.points.ptr<cv::Vec3f>(row);
      float* gap = result.gap.ptr<float>(row);
      float* confidence_out = result.confidence.ptr<float>(row);
      for (int col = 0; col < size.width; ++col) {
        points[col] = cv::Vec3f(u[col], v[col], confidence[col]);
        depth[col] = u[col] + v[col];
        gap[col] = v[col];
        confidence_out[col] = confidence[col];
      }
    }
  };
  std::vector<std::thread> workers;
  for (int thread = 1; thread < threads; ++thread) {
    workers.emplace_back(band, size.height * thread / threads, size.height * (thread + 1) / threads);
  }
  band(0, size.height / threads);
  for (std::thread& worker : workers) worker.join();
  return result;
}

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Each iteration runs the streaming pass and then Triangulate, so that both see the same machine state (load,
// allocator, caches); the benchmark's time is Triangulate's alone (manual time).
void RunTriangulate(benchmark::State& state, Method method, bool refine) {
  const BenchData& data = Data();
  CodeMap codes = data.codes;
  if (method == Method::kColumnPlane) codes.v = cv::Mat();
  TriangulateOptions options;
  options.method = method;
  options.refine_ray_ray = refine;
  const int threads = state.range(0) > 0 ? static_cast<int>(state.range(0))
                                         : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  options.threads = threads;
  // Warm-up: the first use of the heap faults its pages in (Triangulate then reuses them).
  benchmark::DoNotOptimize(StreamingPass(codes, codes.HasV(), threads).depth.data);
  int num_points = 0;
  double best_reference_seconds = std::numeric_limits<double>::infinity(), triangulate_seconds = 0;
  for (auto _ : state) {
    auto start = std::chrono::steady_clock::now();
    {
      const DepthResult reference = StreamingPass(codes, codes.HasV(), threads);
      benchmark::DoNotOptimize(reference.depth.data);
      benchmark::ClobberMemory();
    }
    best_reference_seconds = std::min(best_reference_seconds, SecondsSince(start));
    start = std::chrono::steady_clock::now();
    const DepthResult result = Triangulate(data.rig, data.rays, codes, options);
    benchmark::DoNotOptimize(result.depth.data);
    const double seconds = SecondsSince(start);
    triangulate_seconds += seconds;
    state.SetIterationTime(seconds);
    num_points = result.num_points;
  }
  if (num_points != kCameraWidth * kCameraHeight) state.SkipWithError("not every pixel gave a point");
  const double iterations = static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(kCameraWidth) * kCameraHeight);
  // Throughput ratio (pixels / mean t_triangulate) / (pixels / best t_reference): the streaming pass's best time
  // is the roofline, as near to the machine's limit as this run got.
  state.counters["roofline_ratio"] = best_reference_seconds / (triangulate_seconds / iterations);
  state.counters["reference_ms"] = best_reference_seconds * 1e3;
  state.counters["threads"] = threads;
}

void BM_TriangulateRayRay(benchmark::State& state) { RunTriangulate(state, Method::kRayRay, true); }
void BM_TriangulateRayRayMidpoint(benchmark::State& state) { RunTriangulate(state, Method::kRayRay, false); }
void BM_TriangulateColumnPlane(benchmark::State& state) { RunTriangulate(state, Method::kColumnPlane, true); }

void BM_CameraRayTable(benchmark::State& state) {
  const RigCalibration rig = BenchRig();
  for (auto _ : state) {
    const cv::Mat rays = CameraRayTable(rig.camera);
    benchmark::DoNotOptimize(rays.data);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(kCameraWidth) * kCameraHeight);
}

BENCHMARK(BM_TriangulateRayRay)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(BM_TriangulateRayRayMidpoint)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(BM_TriangulateColumnPlane)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseManualTime();
BENCHMARK(BM_CameraRayTable)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace stria

int main(int argc, char** argv) {
  // Keep freed maps in the heap rather than returning them to the kernel, so that each iteration measures the work
  // and not the page faults of fresh memory (which in a VM cost more than the streaming pass itself), as in a
  // long-running scanner process.
  constexpr int kOneGigabyte = 1 << 30;
  mallopt(M_MMAP_THRESHOLD, kOneGigabyte);
  mallopt(M_TRIM_THRESHOLD, kOneGigabyte);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
