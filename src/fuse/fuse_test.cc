#include "fuse/fuse.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <set>
#include <tuple>

#include <gtest/gtest.h>

#include "fuse/fuse_test_scene.h"
#include "geometry/random_draw.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;

// One small turntable scan shared by the tests (0.4-scale rig: 512x410 camera; 12 views of a 100 mm bunny at
// 500 mm; truth depth with 0.05 mm noise along the ray).
const TurntableScene& Scene() {
  static const TurntableScene scene = [] {
    TurntableSceneOptions options;
    options.work_folder = MakeTestFolder() + "/scene";
    return MakeTurntableScene(options);
  }();
  return scene;
}

// Truth samples scored per model. Under the sanitizers (CI's time budget: docs/fusion.md) fewer samples and
// vertices are scored (ScoreModel thins to 12 000 vertices there) and the refined-pose fusion, which only chains
// RegisterViews and Fuse, is skipped; the asserts are the same.
#if defined(STRIA_SANITIZED_BUILD)
constexpr bool kSanitized = true;
constexpr int kTruthSamples = 15000;
#else
constexpr bool kSanitized = false;
constexpr int kTruthSamples = 40000;
#endif

FuseOptions SmallOptions() {
  FuseOptions options;
  options.tsdf.voxel_mm = 0.5;
  options.box_min = Eigen::Vector3d::Constant(-60);
  options.box_max = Eigen::Vector3d::Constant(60);
  return options;
}

double RotationErrorDeg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::AngleAxisd delta(a.rotation * b.rotation.transpose());
  return std::abs(delta.angle()) * 180 / kPi;
}

// The error of a camera pose as the worst displacement it causes over the object (a 60 mm ball): rotation and
// translation together, in mm.
double PoseErrorMm(const Rigid3d& estimate, const Rigid3d& truth) {
  const Rigid3d delta = estimate * Inverse(truth);
  double worst = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d p = truth * (sign * 60 * Eigen::Vector3d::Unit(axis));
      worst = std::max(worst, (delta * p - p).norm());
    }
  }
  return worst;
}

TriangleMesh SphereByExtraction(double radius, double voxel, int n, const Eigen::Vector3d& centre) {
  std::vector<float> values(static_cast<size_t>(n) * n * n);
  const Eigen::Vector3d origin = centre - Eigen::Vector3d::Constant(voxel * (n - 1) / 2.0);
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        const Eigen::Vector3d x = origin + voxel * Eigen::Vector3d(i, j, k);
        values[i + n * (j + n * k)] = static_cast<float>((x - centre).norm() - radius);
      }
    }
  }
  return ExtractZeroLevel(values, n, n, n, origin, voxel);
}

TEST(ExtractZeroLevel, SphereIsClosedManifoldAndOnTheSurface) {
  const Eigen::Vector3d centre(0.3, -0.2, 0.1);
  const TriangleMesh mesh = SphereByExtraction(10.0, 0.5, 48, centre);
  const MeshTopology topology = CheckMeshTopology(mesh);
  EXPECT_TRUE(topology.watertight_manifold());
  EXPECT_EQ(topology.components, 1);
  EXPECT_EQ(topology.euler_characteristic, 2);  // a sphere
  double worst = 0;
  for (const Eigen::Vector3d& v : mesh.vertices) worst = std::max(worst, std::abs((v - centre).norm() - 10.0));
  // Linear interpolation of an exact distance on 0.5 mm voxels: the chord error, far below a voxel.
  EXPECT_LT(worst, 0.02);
  // Normals point out of the object (toward positive values).
  int outward = 0;
  for (const Eigen::Vector3i& f : mesh.faces) {
    const Eigen::Vector3d n = (mesh.vertices[f(1)] - mesh.vertices[f(0)]).cross(mesh.vertices[f(2)] - mesh.vertices[f(0)]);
    outward += n.dot(mesh.vertices[f(0)] - centre) > 0;
  }
  EXPECT_EQ(outward, static_cast<int>(mesh.faces.size()));
}

TEST(CheckMeshTopology, FindsHolesFlipsAndPinches) {
  TriangleMesh mesh = SphereByExtraction(5.0, 0.5, 28, Eigen::Vector3d::Zero());
  ASSERT_TRUE(CheckMeshTopology(mesh).watertight_manifold());
  TriangleMesh holed = mesh;
  holed.faces.pop_back();
  EXPECT_EQ(CheckMeshTopology(holed).boundary_edges, 3);
  EXPECT_FALSE(CheckMeshTopology(holed).watertight_manifold());
  TriangleMesh flipped = mesh;
  std::swap(flipped.faces[0](1), flipped.faces[0](2));
  EXPECT_EQ(CheckMeshTopology(flipped).misoriented_edges, 3);
  // Two spheres sharing one vertex: every edge is fine, the shared vertex is not a single fan.
  TriangleMesh pinched = mesh;
  const int offset = static_cast<int>(pinched.vertices.size());
  pinched.Append(mesh);
  // Give the copy's vertex 0 the original's index: the two closed surfaces now share one vertex.
  for (Eigen::Vector3i& f : pinched.faces) {
    for (int k = 0; k < 3; ++k) {
      if (f(k) == offset) f(k) = 0;
    }
  }
  const MeshTopology pinched_topology = CheckMeshTopology(pinched);
  EXPECT_EQ(pinched_topology.boundary_edges, 0);
  EXPECT_EQ(pinched_topology.non_manifold_vertices, 1);
  EXPECT_FALSE(pinched_topology.watertight_manifold());
}

// PCL trap: pcl::VoxelGrid refuses leaf sizes whose grid over the cloud's bounds exceeds 2^31 cells and returns
// the input unchanged. A 200 mm cloud at a 0.05 mm leaf is 4000^3 = 6.4e10 cells.
TEST(VoxelDownsample, FineLeafOnLargeCloudStillThins) {
  std::mt19937_64& rng = TestRng();
  std::uniform_real_distribution<float> uniform(-100.0f, 100.0f);
  OrientedCloud cloud;
  const double leaf = 0.05;
  std::set<std::tuple<int64_t, int64_t, int64_t>> cells;
  for (int n = 0; n < 20000; ++n) {
    // Pairs of points in the same cell, so thinning must halve the count.
    const Eigen::Vector3f p = DrawVector3(uniform, rng);
    const Eigen::Vector3f base = ((p / static_cast<float>(leaf)).array().floor() + 0.25f).matrix() *
                                 static_cast<float>(leaf);
    for (float offset : {0.0f, 0.5f * static_cast<float>(leaf)}) {
      cloud.points.push_back(base + Eigen::Vector3f::Constant(offset * 0.5f));
      cloud.normals.push_back(Eigen::Vector3f::UnitZ());
      cloud.weights.push_back(1.0f);
    }
    const Eigen::Vector3d cell = (base.cast<double>() / leaf).array().floor();
    cells.emplace(static_cast<int64_t>(cell.x()), static_cast<int64_t>(cell.y()), static_cast<int64_t>(cell.z()));
  }
  const OrientedCloud thinned = VoxelDownsample(cloud, leaf);
  EXPECT_EQ(thinned.size(), cells.size());
  EXPECT_LT(thinned.size(), cloud.size());
  for (const Eigen::Vector3f& n : thinned.normals) EXPECT_NEAR(n.norm(), 1.0f, 1e-5f);
}

// PCL trap: normals estimated in the camera frame face the camera; moved with the points they must still face
// that camera's centre in the turntable frame (re-estimating there would orient them toward the wrong viewpoint).
TEST(FilterView, NormalsFaceTheSensorAfterTheTransform) {
  const TurntableScene& scene = Scene();
  const FuseView& view = scene.views[3];
  const FilteredView filtered = FilterView(view.points, view.confidence, view.camera_from_turntable,
                                           Eigen::Vector3d::Constant(-60), Eigen::Vector3d::Constant(60), {});
  ASSERT_GT(filtered.cloud.size(), 1000u);
  const Rigid3d turntable_from_camera = Inverse(view.camera_from_turntable);
  const OrientedCloud moved = TransformCloud(filtered.cloud, turntable_from_camera);
  const Eigen::Vector3f camera_centre = turntable_from_camera.translation.cast<float>();
  int facing = 0;
  for (size_t n = 0; n < moved.size(); ++n) facing += moved.normals[n].dot(camera_centre - moved.points[n]) > 0;
  EXPECT_EQ(facing, static_cast<int>(moved.size()));
  const ViewFilterStats& stats = filtered.stats;
  std::printf("view 3: %d points, %d outside the box, %d edges, %d outliers, %d grazing, %d kept\n",
              stats.input_points, stats.outside_box, stats.edges, stats.outliers, stats.grazing, stats.kept);
  EXPECT_GT(stats.kept, (stats.input_points - stats.outside_box) / 3);
  EXPECT_GT(filtered.stats.outside_box, 0);  // the backdrop
}

std::vector<OrientedCloud> FilteredClouds(const TurntableScene& scene) {
  std::vector<OrientedCloud> clouds;
  for (const FuseView& view : scene.views) {
    clouds.push_back(FilterView(view.points, view.confidence, view.camera_from_turntable,
                                Eigen::Vector3d::Constant(-60), Eigen::Vector3d::Constant(60), {})
                         .cloud);
  }
  return clouds;
}

// Views 1..11 perturbed by 1 deg about a random axis through the turntable's origin (the object's centre) and
// 1 mm in a random direction, both in the turntable frame (view 0 anchors the frame).
std::vector<Rigid3d> Perturbed(const TurntableScene& scene, std::mt19937_64* rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Rigid3d> poses;
  for (size_t i = 0; i < scene.views.size(); ++i) {
    const Rigid3d& truth = scene.views[i].camera_from_turntable;
    if (i == 0) {
      poses.push_back(truth);
      continue;
    }
    const Eigen::Vector3d axis = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
    const Eigen::Vector3d shift = Eigen::Vector3d(normal(*rng), normal(*rng), normal(*rng)).normalized();
    const Rigid3d delta(AxisAngle(axis, kPi / 180), shift);
    poses.push_back(truth * delta);
  }
  return poses;
}

// The registration options of the tests: clouds thinned to 2 mm (not 1 mm) for speed.
RegisterOptions TestRegisterOptions() {
  RegisterOptions options;
  options.leaf_mm = 2.0;
  return options;
}

// Registration recovers poses perturbed by 1 deg and 1 mm; PCL's defaults (10 iterations, no distance
// rejection, every view straight to the others at their perturbed poses) do not get as close.
TEST(RegisterViews, RecoversPerturbedPosesAndPclDefaultsDoNot) {
  const TurntableScene& scene = Scene();
  const std::vector<OrientedCloud> clouds = FilteredClouds(scene);
  const std::vector<Rigid3d> initial = Perturbed(scene, &TestRng());
  double initial_worst = 0;
  for (size_t i = 1; i < initial.size(); ++i) {
    initial_worst = std::max(initial_worst, PoseErrorMm(initial[i], scene.views[i].camera_from_turntable));
  }
  const auto start = std::chrono::steady_clock::now();
  const RegisterResult result = RegisterViews(clouds, initial, TestRegisterOptions());
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  double worst_deg = 0, worst_mm = 0, worst_t = 0;
  for (size_t i = 1; i < initial.size(); ++i) {
    const Rigid3d& truth = scene.views[i].camera_from_turntable;
    worst_deg = std::max(worst_deg, RotationErrorDeg(result.camera_from_turntable[i], truth));
    worst_mm = std::max(worst_mm, PoseErrorMm(result.camera_from_turntable[i], truth));
    worst_t = std::max(worst_t, (Inverse(result.camera_from_turntable[i]).translation -
                                 Inverse(truth).translation).norm());
  }
  std::printf("registration: initial worst displacement %.3f mm; refined worst %.4f deg, camera centre %.4f mm, "
              "displacement over a 60 mm ball %.4f mm (%d rounds, %.1f s)\n",
              initial_worst, worst_deg, worst_t, worst_mm, result.rounds_run, seconds);
  // Measured 0.156 deg and 0.276 mm (10 rounds, 2 mm thinning) from 1 deg and 2.03 mm.
  EXPECT_LT(worst_deg, 0.25);  // from 1 deg
  EXPECT_LT(worst_mm, 0.4);    // from 2.03 mm
  // Point-to-point distances to the nearest neighbour of the other views' 1 mm-thinned clouds: the sampling
  // spacing dominates them, not the noise.
  for (size_t i = 1; i < initial.size(); ++i) EXPECT_LT(result.rms_mm[i], 0.6) << "view " << i;

  RegisterOptions pcl_defaults = TestRegisterOptions();
  pcl_defaults.grow_from_reference = false;
  pcl_defaults.rounds = 1;
  pcl_defaults.max_iterations = 10;
  pcl_defaults.max_correspondence_mm = 1e10;  // PCL's sqrt(DBL_MAX): no rejection
  pcl_defaults.final_correspondence_mm = 1e10;
  pcl_defaults.transformation_epsilon = 1e-10;
  const RegisterResult naive = RegisterViews(clouds, initial, pcl_defaults);
  double naive_worst_mm = 0;
  for (size_t i = 1; i < initial.size(); ++i) {
    naive_worst_mm = std::max(naive_worst_mm,
                              PoseErrorMm(naive.camera_from_turntable[i], scene.views[i].camera_from_turntable));
  }
  std::printf("registration with PCL's defaults: worst displacement %.4f mm\n", naive_worst_mm);
  EXPECT_GT(naive_worst_mm, 2 * worst_mm);
}

TEST(Fuse, KnownPosesGiveAnAccurateWatertightBunny) {
  const TurntableScene& scene = Scene();
  FuseOptions options = SmallOptions();
  options.skip_registration = true;
  const FuseResult result = Fuse(scene.rig.camera, scene.views, options);
  std::printf("%s", result.BriefReport().c_str());
  EXPECT_TRUE(result.topology.watertight_manifold());
  EXPECT_EQ(result.topology.components, 1);
  const ModelScore score = ScoreModel(result.mesh, scene, 0.25, 1.0, kTruthSamples, &result.vertex_observed);
  std::printf("known poses: measured vertices %.1f %%, hole filling's accuracy %.3f mm\n",
              100 * score.measured_vertex_fraction, score.fill_accuracy_mm);
  std::printf("known poses: accuracy median %.4f mm, p90 %.4f mm\n", score.accuracy_median_mm, score.accuracy_p90_mm);
  std::printf("known poses: accuracy %.4f mm, completeness %.4f mm, precision %.4f, recall %.4f, F@0.25 %.4f "
              "(observed %.1f %% of the truth)\n",
              score.accuracy_mm, score.completeness_mm, score.precision, score.recall, score.fscore,
              100 * score.observed_fraction);
  // The 0.4-scale rig: pixels of 0.7 mm at 500 mm, 0.5 mm voxels, 0.05 mm depth noise. The F >= 0.95 is
  // for the full rig (0.28 mm pixels; FullSizeBunny below); here the coarser sampling leaves more of the observed
  // truth between measured patches.
  EXPECT_LT(score.accuracy_mm, 0.1);
  EXPECT_LT(score.completeness_mm, 0.2);
  EXPECT_GT(score.fscore, 0.9);
  EXPECT_GT(score.observed_fraction, 0.8);
}

TEST(Fuse, RefinedPosesFromPerturbedOnesGiveTheSameModel) {
  if (kSanitized) {
    GTEST_SKIP() << "under the sanitizers: registration and fusion each run in the tests above; this one chains them";
  }
  const TurntableScene& scene = Scene();
  std::vector<FuseView> views = scene.views;
  FuseOptions options = SmallOptions();
  options.registration = TestRegisterOptions();
  const std::vector<Rigid3d> initial = Perturbed(scene, &TestRng());
  for (size_t i = 0; i < views.size(); ++i) views[i].camera_from_turntable = initial[i];
  const FuseResult result = Fuse(scene.rig.camera, views, options);
  EXPECT_TRUE(result.topology.watertight_manifold());
  const ModelScore score = ScoreModel(result.mesh, scene, 0.25, 1.0, kTruthSamples, &result.vertex_observed);
  std::printf("perturbed then refined: accuracy %.4f mm, completeness %.4f mm, F@0.25 %.4f\n", score.accuracy_mm,
              score.completeness_mm, score.fscore);
  EXPECT_LT(score.accuracy_mm, 0.1);
  EXPECT_LT(score.completeness_mm, 0.2);
  EXPECT_GT(score.fscore, 0.9);
}

// The figures on the full rig (1280x1024, 12 views, 100 mm bunny at 500 mm, 0.5 mm voxels): minutes, so
// not in the suite; run with --gtest_also_run_disabled_tests --gtest_filter='*FullSize*'.
TEST(Fuse, DISABLED_FullSizeBunny) {
  TurntableSceneOptions scene_options;
  scene_options.rig_scale = 1.0;
  scene_options.work_folder = MakeTestFolder() + "/scene";
  const TurntableScene scene = MakeTurntableScene(scene_options);
  FuseOptions options = SmallOptions();
  options.skip_registration = true;
  const FuseResult result = Fuse(scene.rig.camera, scene.views, options);
  std::printf("%s", result.BriefReport().c_str());
  EXPECT_TRUE(result.topology.watertight_manifold());
  const ModelScore score = ScoreModel(result.mesh, scene, 0.25, 0.5, 300000, &result.vertex_observed);
  std::printf("full size, known poses: accuracy %.4f mm (median %.4f, p90 %.4f), completeness %.4f mm, F@0.25 %.4f "
              "(observed %.1f %% of the truth; measured vertices %.1f %%, hole filling %.3f mm)\n",
              score.accuracy_mm, score.accuracy_median_mm, score.accuracy_p90_mm, score.completeness_mm,
              score.fscore, 100 * score.observed_fraction, 100 * score.measured_vertex_fraction,
              score.fill_accuracy_mm);
  EXPECT_LT(score.accuracy_mm, 0.1);
  EXPECT_LT(score.completeness_mm, 0.2);
  EXPECT_GT(score.fscore, 0.95);
  std::vector<FuseView> views = scene.views;
  const std::vector<Rigid3d> initial = Perturbed(scene, &TestRng());
  for (size_t i = 0; i < views.size(); ++i) views[i].camera_from_turntable = initial[i];
  options.skip_registration = false;
  const FuseResult refined = Fuse(scene.rig.camera, views, options);
  double worst_mm = 0;
  for (size_t i = 1; i < views.size(); ++i) {
    worst_mm = std::max(worst_mm, PoseErrorMm(refined.camera_from_turntable[i], scene.views[i].camera_from_turntable));
  }
  const ModelScore refined_score = ScoreModel(refined.mesh, scene, 0.25, 0.5, 300000, &refined.vertex_observed);
  std::printf("full size, perturbed 1 deg + 1 mm then refined: worst pose displacement %.4f mm; accuracy %.4f mm, "
              "completeness %.4f mm, F@0.25 %.4f, watertight %d\n",
              worst_mm, refined_score.accuracy_mm, refined_score.completeness_mm, refined_score.fscore,
              refined.topology.watertight_manifold());
  EXPECT_LT(refined_score.accuracy_mm, 0.1);
  EXPECT_LT(refined_score.completeness_mm, 0.2);
  EXPECT_GT(refined_score.fscore, 0.95);
}

TEST(Fuse, BadInputNamesTheView) {
  const TurntableScene& scene = Scene();
  std::vector<FuseView> views(scene.views.begin(), scene.views.begin() + 2);
  views[1].has_pose = false;
  EXPECT_EQ(InputErrorText([&] { Fuse(scene.rig.camera, views, SmallOptions()); }),
            "view 1: has no pose (camera_from_turntable). Record the view's turntable angle in the session, or "
            "drop the view");
  views[1].has_pose = true;
  views[1].points = views[1].points.clone();  // a cv::Mat copy shares the scene's pixels
  views[1].points.setTo(cv::Scalar::all(std::numeric_limits<double>::quiet_NaN()));
  const std::string empty = InputErrorText([&] { Fuse(scene.rig.camera, views, SmallOptions()); });
  EXPECT_EQ(empty.rfind("view 1: no point survives filtering (0 decoded", 0), 0u) << empty;
  views.clear();
  EXPECT_EQ(InputErrorText([&] { Fuse(scene.rig.camera, views, SmallOptions()); }),
            "fusion: no views were given. Give at least one reconstructed view");
}

TEST(WriteFuseOutputs, WritesReadableMeshesAndClouds) {
  const TurntableScene& scene = Scene();
  std::vector<FuseView> views(scene.views.begin(), scene.views.begin() + 3);
  FuseOptions options = SmallOptions();
  options.skip_registration = true;
  options.tsdf.voxel_mm = 1.0;
  const FuseResult result = Fuse(scene.rig.camera, views, options);
  const std::string folder = MakeTestFolder();
  WriteFuseOutputs(folder, result);
  for (const char* name : {"mesh.ply", "mesh.stl", "mesh.obj"}) {
    const TriangleMesh read = ReadMesh(folder + "/" + name);
    EXPECT_EQ(read.faces.size(), result.mesh.faces.size()) << name;
    EXPECT_TRUE(CheckMeshTopology(read).watertight_manifold()) << name;
  }
  const std::string pcd = ReadFile(folder + "/cloud.pcd");
  EXPECT_NE(pcd.find("FIELDS x y z normal_x normal_y normal_z curvature\n"), std::string::npos);
  EXPECT_NE(pcd.find("POINTS " + std::to_string(result.cloud.size()) + "\nDATA binary\n"), std::string::npos);
  EXPECT_EQ(pcd.size() - (pcd.find("DATA binary\n") + 12), result.cloud.size() * 28);
  EXPECT_NE(ReadFile(folder + "/fuse.json").find("\"watertight_manifold\": true"), std::string::npos);
}

}  // namespace
}  // namespace stria
