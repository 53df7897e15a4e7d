// The carve: octree (CarveWithOctree) against the dense grid (CarveDense) at the same voxel size, on the exact
// depth maps of the simulated bunny (100 mm) on a turntable, 12 views, half-size rig (640x512 camera), box
// 160 x 160 x 160 mm. Both are run in this binary with the same OpenMP threads; the octree's result must equal
// the dense grid's voxel for voxel (the benchmark aborts otherwise).
// Counters:
//   dense_ratio    dense grid's carve time / octree's carve time (same run, same evidence)
//   nodes          octree nodes (octree) or voxels (dense)
//   volume_mb      memory of the volume's storage plus the free-depth pyramids, MiB
//   carve_voxels   finest voxels left in the carve
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <vector>

#include <benchmark/benchmark.h>

#include "carve/carve.h"
#include "geometry/turntable.h"
#include "sim/sim_rig.h"
#include "sim/turntable.h"

namespace stria {
namespace {

constexpr int kViews = 12;
constexpr double kMiB = 1024.0 * 1024.0;

struct Scan {
  RigCalibration rig;
  std::vector<CarveView> views;
};

const Scan& BunnyScan() {
  static const Scan scan = [] {
    Scan s;
    SimRigOptions options;
    options.rig = ScaledSimCalibration(0.5);
    options.photometry.supersampling = 1;
    options.scene.name = "bunny";
    options.scene.size_mm = 100;
    options.scene.turntable = true;
    s.rig = options.rig;
    for (int k = 0; k < kViews; ++k) {
      options.scene.turntable_deg = 360.0 * k / kViews;
      const SimRig rig(options);
      CarveView view;
      view.view = k;
      view.camera_from_turntable = CameraFromTurntable(SceneTurntableAxis(options.scene), options.scene.turntable_deg);
      view.depth = rig.truth().depth.clone();
      view.depth.setTo(std::numeric_limits<float>::quiet_NaN(), rig.truth().label != 2);  // lit pixels only
      s.views.push_back(view);
    }
    return s;
  }();
  return scan;
}

CarveOptions Options(double voxel_mm) {
  CarveOptions options;
  options.voxel_mm = voxel_mm;
  options.box_min_mm = Eigen::Vector3d(-80, -80, -80);
  options.box_max_mm = Eigen::Vector3d(80, 80, 80);
  options.margin_mm = 0.5;
  return options;
}

struct DenseResult {
  std::vector<VoxelState> states;
  CarveStats stats;
};

const DenseResult& Dense(double voxel_mm) {
  static std::map<double, DenseResult> cache;
  auto it = cache.find(voxel_mm);
  if (it == cache.end()) {
    DenseResult result;
    result.states = CarveDense(BunnyScan().rig, BunnyScan().views, Options(voxel_mm), &result.stats);
    it = cache.emplace(voxel_mm, std::move(result)).first;
  }
  return it->second;
}

double VoxelOf(const benchmark::State& state) { return static_cast<double>(state.range(0)) / 4.0; }

void BM_CarveOctree(benchmark::State& state) {
  const double voxel = VoxelOf(state);
  const DenseResult& dense = Dense(voxel);
  CarveStats stats;
  CarveOctree octree;
  for (auto _ : state) {
    octree = CarveWithOctree(BunnyScan().rig, BunnyScan().views, Options(voxel), &stats);
    benchmark::DoNotOptimize(octree.nodes().data());
  }
  if (octree.ToDense() != dense.states) {
    std::fprintf(stderr, "carve_bench: the octree and the dense grid differ at %.2f mm voxels\n", voxel);
    std::abort();
  }
  state.counters["dense_ratio"] = dense.stats.seconds_carve / stats.seconds_carve;
  state.counters["nodes"] = static_cast<double>(stats.nodes);
  state.counters["volume_mb"] = static_cast<double>(stats.memory_bytes) / kMiB;
  state.counters["carve_voxels"] = static_cast<double>(stats.unknown_voxels);
}

void BM_CarveDense(benchmark::State& state) {
  const double voxel = VoxelOf(state);
  CarveStats stats;
  for (auto _ : state) {
    const std::vector<VoxelState> states = CarveDense(BunnyScan().rig, BunnyScan().views, Options(voxel), &stats);
    benchmark::DoNotOptimize(states.data());
  }
  state.counters["nodes"] = static_cast<double>(stats.nodes);
  state.counters["volume_mb"] = static_cast<double>(stats.memory_bytes) / kMiB;
  state.counters["carve_voxels"] = static_cast<double>(stats.unknown_voxels);
}

// Voxel sizes in quarter millimetres: 2 mm and 1 mm.
BENCHMARK(BM_CarveOctree)->Arg(8)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_CarveDense)->Arg(8)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace stria

BENCHMARK_MAIN();
