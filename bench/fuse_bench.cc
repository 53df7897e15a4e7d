// Fusion of 12 turntable views of the simulated bunny (100 mm at 500 mm, 0.05 mm depth noise, known poses):
// Stria's Fuse (filtering + TSDF + hole filling + marching tetrahedra) against Open3D 0.16's ScalableTSDFVolume
// (Debian's python3-open3d, run as bench/open3d_tsdf.py) on the SAME depth maps, intrinsics and poses. The
// camera has no lens distortion here, because Open3D's pinhole model has none; points outside the working box are
// dropped from Open3D's depth maps, as Stria's filter crops them. Both volumes use 0.5 mm voxels and
// a 2 mm truncation. Both meshes are scored against the truth mesh by the same code (ScoreModel of
// src/fuse/fuse_test_scene.h: every vertex whose nearest truth sample is observed, so Stria's hole filling is
// not counted apart).
//
// The rig is the 0.4-scale one of fuse/fuse_test by default (512x410 camera); STRIA_FUSE_BENCH_RIG_SCALE=1 runs
// the full 1280x1024 rig; STRIA_FUSE_BENCH_VOXEL_MM sets the voxel (0.5 mm). The ctest smoke run, and any run under
// the sanitizers, uses a 0.15-scale rig and 1 mm voxels.
// Counters:
//   stria_s, stria_tsdf_s      Stria's whole Fuse call / its TSDF + extraction stage, wall seconds
//   open3d_s                   Open3D's integrate + extract_triangle_mesh, wall seconds (inside Python)
//   open3d_over_stria_tsdf     open3d_s / stria_tsdf_s (> 1: Stria is faster)
//   *_accuracy_mm, *_completeness_mm, *_fscore    against the truth, tau 0.25 mm, observed parts
//   stria_measured_accuracy_mm, stria_measured_fscore   Stria's measured vertices only (FuseResult::vertex_observed)
//   stria_fill_accuracy_mm     mean distance of Stria's hole-filling vertices to the truth
//   stria_measured_vertex_fraction   share of Stria's vertices on the measured surface
//   *_watertight               1 when the mesh is a closed 2-manifold (CheckMeshTopology)
//   peak_rss_mb                this process's peak RSS (scene, both meshes, Stria's volume)
//   open3d_peak_rss_mb         the Python process's peak RSS
//   open3d_available           0 when /usr/bin/python3 cannot import open3d (then the Open3D counters are absent)
#include <sys/resource.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include <benchmark/benchmark.h>

#include "fuse/fuse.h"
#include "fuse/fuse_test_scene.h"
#include "geometry/mesh.h"
#include "util/file_util.h"
#include "util/json_writer.h"

#ifndef STRIA_BENCH_SOURCE_DIR
#error "STRIA_BENCH_SOURCE_DIR must name the folder of open3d_tsdf.py"
#endif

namespace stria {
namespace {

#if defined(STRIA_SANITIZED_BUILD)
constexpr double kDefaultRigScale = 0.15;
constexpr double kDefaultVoxelMm = 1.0;
#else
constexpr double kDefaultRigScale = 0.4;
constexpr double kDefaultVoxelMm = 0.5;
#endif

// A positive number from the environment variable `name` no larger than `max`, else `fallback`.
double EnvNumber(const char* name, double fallback, double max) {
  const char* text = std::getenv(name);
  if (text == nullptr || *text == 0) return fallback;
  const double value = std::atof(text);
  if (!(value > 0 && value <= max)) {
    std::fprintf(stderr, "%s=%s: must be in (0, %g]; using %g\n", name, text, max, fallback);
    return fallback;
  }
  return value;
}

double RigScale() { return EnvNumber("STRIA_FUSE_BENCH_RIG_SCALE", kDefaultRigScale, 1.0); }
// The ctest smoke run sets STRIA_FUSE_BENCH_VOXEL_MM=1 and a 0.15 rig scale (bench/CMakeLists.txt).
double VoxelMm() { return EnvNumber("STRIA_FUSE_BENCH_VOXEL_MM", kDefaultVoxelMm, 10.0); }

std::string BenchFolder() {
  const std::filesystem::path folder = std::filesystem::temp_directory_path() / "stria_fuse_bench";
  std::filesystem::remove_all(folder);
  MakeDirectories(folder.string());
  return folder.string();
}

const TurntableScene& Scene() {
  static const TurntableScene scene = [] {
    TurntableSceneOptions options;
    options.rig_scale = RigScale();
    options.lens_distortion = false;
    options.work_folder = BenchFolder() + "/scene";
    return MakeTurntableScene(options);
  }();
  return scene;
}

// The depth maps (camera Z, 0 where none) as raw float32 and scene.json for open3d_tsdf.py. Points outside the
// working box (backdrop, plate) are dropped, as Stria's filter crops them (Open3D has no box, only a depth cut;
// Stria still uses them as free-space evidence, Open3D gets nothing from them).
void WriteOpen3dInput(const TurntableScene& scene, const std::string& folder, double truncation_mm,
                      const Eigen::Vector3d& box_min, const Eigen::Vector3d& box_max) {
  const LensModel& camera = scene.rig.camera;
  JsonWriter json;
  json.BeginObject();
  json.Add("width", camera.width).Add("height", camera.height);
  json.Add("fx", camera.fx).Add("fy", camera.fy).Add("cx", camera.cx).Add("cy", camera.cy);
  json.Add("voxel_mm", VoxelMm()).Add("truncation_mm", truncation_mm).Add("depth_trunc_mm", 2000.0);
  json.BeginArray("views");
  for (size_t i = 0; i < scene.views.size(); ++i) {
    const FuseView& view = scene.views[i];
    const Rigid3d turntable_from_camera = Inverse(view.camera_from_turntable);
    std::string bytes(static_cast<size_t>(camera.width) * static_cast<size_t>(camera.height) * 4, '\0');
    float* depth = reinterpret_cast<float*>(bytes.data());
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const cv::Vec3f& p = view.points.at<cv::Vec3f>(v, u);
        const Eigen::Vector3d in_turntable = turntable_from_camera * Eigen::Vector3d(p[0], p[1], p[2]);
        const bool inside = std::isfinite(p[2]) && (in_turntable.array() >= box_min.array()).all() &&
                            (in_turntable.array() <= box_max.array()).all();
        depth[static_cast<size_t>(v) * static_cast<size_t>(camera.width) + static_cast<size_t>(u)] =
            inside ? p[2] : 0.0f;
      }
    }
    const std::string name = "depth_" + std::to_string(i) + ".f32";
    WriteFileAtomic(folder + "/" + name, bytes);
    json.BeginObject().Add("depth", name);
    json.BeginArray("camera_from_turntable");
    const Rigid3d& pose = view.camera_from_turntable;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) json.AddElement(pose.rotation(r, c));
      json.AddElement(pose.translation(r));
    }
    for (const double x : {0.0, 0.0, 0.0, 1.0}) json.AddElement(x);
    json.EndArray();
    json.EndObject();
  }
  json.EndArray();
  json.EndObject();
  WriteFileAtomic(folder + "/scene.json", json.str());
}

// The number after "key": in a one-line JSON object; NaN when absent.
double JsonNumber(const std::string& text, const std::string& key) {
  const size_t at = text.find("\"" + key + "\":");
  if (at == std::string::npos) return std::numeric_limits<double>::quiet_NaN();
  return std::atof(text.c_str() + at + key.size() + 3);
}

// Runs a shell command, returning its stdout and exit status.
int RunCommand(const std::string& command, std::string* output) {
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return -1;
  std::array<char, 4096> buffer{};
  while (fgets(buffer.data(), static_cast<int>(buffer.size()), pipe) != nullptr) *output += buffer.data();
  return pclose(pipe);
}

double PeakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // KiB on Linux
}

void AddScore(benchmark::State& state, const std::string& prefix, const ModelScore& score, const TriangleMesh& mesh) {
  state.counters[prefix + "_accuracy_mm"] = score.accuracy_mm;
  state.counters[prefix + "_completeness_mm"] = score.completeness_mm;
  state.counters[prefix + "_fscore"] = score.fscore;
  state.counters[prefix + "_watertight"] = CheckMeshTopology(mesh).watertight_manifold() ? 1 : 0;
  state.counters[prefix + "_faces"] = static_cast<double>(mesh.faces.size());
}

void BM_FuseTwelveViews(benchmark::State& state) {
  const TurntableScene& scene = Scene();
  FuseOptions options;
  options.skip_registration = true;  // known poses: both fusers get the same ones
  options.tsdf.voxel_mm = VoxelMm();
  options.tsdf.truncation_mm = 4 * VoxelMm();
  options.box_min = Eigen::Vector3d::Constant(-60);
  options.box_max = Eigen::Vector3d::Constant(60);
  FuseResult result;
  double seconds = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    result = Fuse(scene.rig.camera, scene.views, options);
    seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    benchmark::DoNotOptimize(result.mesh.faces.data());
  }
  double tsdf_seconds = 0;
  for (const FuseStageTime& stage : result.stages) {
    if (stage.name == "tsdf") tsdf_seconds = stage.seconds;
  }
  const double observed_mm = scene.rig.camera.width >= 1280 ? 0.5 : 1.0;  // as fuse/fuse_test
  state.counters["stria_s"] = seconds;
  state.counters["stria_tsdf_s"] = tsdf_seconds;
  AddScore(state, "stria", ScoreModel(result.mesh, scene, 0.25, observed_mm, 40000), result.mesh);
  // The same mesh with its measured vertices and its hole filling scored apart (Open3D's mesh has no filling).
  const ModelScore split = ScoreModel(result.mesh, scene, 0.25, observed_mm, 40000, &result.vertex_observed);
  state.counters["stria_measured_accuracy_mm"] = split.accuracy_mm;
  state.counters["stria_measured_fscore"] = split.fscore;
  state.counters["stria_fill_accuracy_mm"] = split.fill_accuracy_mm;
  state.counters["stria_measured_vertex_fraction"] = split.measured_vertex_fraction;

  // Open3D on the same depth maps.
  const std::string folder = std::filesystem::temp_directory_path() / "stria_fuse_bench" / "open3d";
  MakeDirectories(folder);
  std::string probe;
  const bool available =
      RunCommand("/usr/bin/python3 -c 'import open3d' >/dev/null 2>&1 && echo yes", &probe) == 0 &&
      probe.find("yes") != std::string::npos;
  state.counters["open3d_available"] = available ? 1 : 0;
  if (!available) {
    std::fprintf(stderr, "fuse_bench: /usr/bin/python3 cannot import open3d (Debian package python3-open3d, test "
                         "group of tools/debian-packages.txt); the Open3D comparison is skipped\n");
  } else {
    WriteOpen3dInput(scene, folder, options.tsdf.truncation_mm, options.box_min, options.box_max);
    std::string output;
    const std::string command =
        std::string("/usr/bin/python3 ") + STRIA_BENCH_SOURCE_DIR + "/open3d_tsdf.py " + folder + " 2>&1";
    const int status = RunCommand(command, &output);
    const double integrate = JsonNumber(output, "integrate_s"), extract = JsonNumber(output, "extract_s");
    if (status != 0 || !std::isfinite(integrate)) {
      state.SkipWithError(("open3d_tsdf.py failed: " + output).c_str());
      return;
    }
    const TriangleMesh open3d = ReadMesh(folder + "/open3d_mesh.ply");
    state.counters["open3d_s"] = integrate + extract;
    state.counters["open3d_over_stria_tsdf"] = (integrate + extract) / tsdf_seconds;
    state.counters["open3d_over_stria"] = (integrate + extract) / seconds;
    state.counters["open3d_peak_rss_mb"] = JsonNumber(output, "peak_rss_mb");
    AddScore(state, "open3d", ScoreModel(open3d, scene, 0.25, observed_mm, 40000), open3d);
  }
  state.counters["views"] = static_cast<double>(scene.views.size());
  state.counters["camera_width"] = scene.rig.camera.width;
  state.counters["voxel_mm"] = VoxelMm();
  state.counters["peak_rss_mb"] = PeakRssMb();
}
BENCHMARK(BM_FuseTwelveViews)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace
}  // namespace stria

BENCHMARK_MAIN();
