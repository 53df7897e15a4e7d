// The carve against exact geometry: depth maps ray-cast analytically (a sphere before a far wall) for turntable
// views of a small rig, carved by the octree and the dense grid; and the evaluation's measures on cases whose
// answer is known in closed form.
#include "carve/carve.h"

#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "carve/evaluate_model.h"
#include "carve/projector_shadow.h"
#include "geometry/random_draw.h"
#include "geometry/turntable.h"
#include "util/error.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;

// A 320x256 camera and a 256x192 projector 200 mm to its right, toed in to meet it at 500 mm (the simulated
// rig's geometry at a quarter of its resolution), written out here so the test does not depend on src/sim.
RigCalibration SmallRig() {
  RigCalibration rig;
  rig.camera.width = 320;
  rig.camera.height = 256;
  rig.camera.fx = rig.camera.fy = 450;
  rig.camera.cx = 159.5;
  rig.camera.cy = 127.5;
  rig.camera.dist = {-0.05, 0.02, 0, 0, 0};
  rig.projector.width = 256;
  rig.projector.height = 192;
  rig.projector.fx = rig.projector.fy = 375;
  rig.projector.cx = 127.5;
  rig.projector.cy = 95.5;
  // Projector at (200, 0, 0) in the camera frame, turned about y to look at (0, 0, 500).
  const double toe = std::atan2(200.0, 500.0);
  const Eigen::Matrix3d camera_from_projector = AxisAngle(Eigen::Vector3d::UnitY(), -toe);
  rig.projector_from_camera = Inverse(Rigid3d(camera_from_projector, Eigen::Vector3d(200, 0, 0)));
  return rig;
}

struct SphereScene {
  double radius = 30;           // centred on the turntable frame's origin
  double wall_depth_mm = 750;   // a wall at camera Z = 750, beyond the working box
};

// The exact depth map of the sphere before the wall, seen from `camera_from_turntable`; pixels the projector
// does not light (shadow, or outside its image) are left undecoded, as a decoder would.
cv::Mat RenderDepth(const RigCalibration& rig, const Rigid3d& camera_from_turntable, const SphereScene& scene) {
  const LensModel& camera = rig.camera;
  const Eigen::Vector3d center = camera_from_turntable * Eigen::Vector3d::Zero();
  const Rigid3d camera_from_projector = Inverse(rig.projector_from_camera);
  const Eigen::Vector3d projector_center = camera_from_projector.translation;
  cv::Mat depth(camera.height, camera.width, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  const auto hit_sphere = [&](const Eigen::Vector3d& origin, const Eigen::Vector3d& direction, double* t) {
    const Eigen::Vector3d d = direction.normalized();
    const Eigen::Vector3d f = origin - center;
    const double b = f.dot(d);
    const double disc = b * b - (f.squaredNorm() - scene.radius * scene.radius);
    if (disc < 0) return false;
    *t = (-b - std::sqrt(disc)) / direction.norm();
    return *t > 1e-9;
  };
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      Eigen::Vector3d ray;
      if (!camera.Unproject(Eigen::Vector2d(x, y), &ray)) continue;
      double t = 0;
      Eigen::Vector3d point;
      if (hit_sphere(Eigen::Vector3d::Zero(), ray, &t)) {
        point = t * ray;
      } else {
        point = scene.wall_depth_mm * ray;
      }
      // Lit: in the projector's image and not shadowed by the sphere.
      Eigen::Vector2d q;
      if (!rig.projector.Project(rig.projector_from_camera * point, &q) || !rig.projector.InImage(q)) continue;
      double s = 0;
      const Eigen::Vector3d to_point = point - projector_center;
      if (hit_sphere(projector_center, to_point, &s) && s < 1 - 1e-6) continue;
      depth.at<float>(y, x) = static_cast<float>(point.z());
    }
  }
  return depth;
}

std::vector<CarveView> SphereViews(const RigCalibration& rig, const TurntableAxis& axis, int n,
                                   const SphereScene& scene) {
  std::vector<CarveView> views;
  for (int k = 0; k < n; ++k) {
    CarveView view;
    view.view = k;
    view.camera_from_turntable = CameraFromTurntable(axis, 360.0 * k / n);
    view.depth = RenderDepth(rig, view.camera_from_turntable, scene);
    views.push_back(view);
  }
  return views;
}

std::vector<Eigen::Vector3d> SphereSamples(double radius, int n) {
  std::mt19937_64 rng(kTestSeed);
  std::normal_distribution<double> normal;
  std::vector<Eigen::Vector3d> samples;
  for (int i = 0; i < n; ++i) {
    samples.push_back(radius * DrawVector3(normal, rng).normalized());
  }
  return samples;
}

CarveOptions SphereCarveOptions() {
  CarveOptions options;
  options.box_min_mm = Eigen::Vector3d(-50, -50, -50);
  options.box_max_mm = Eigen::Vector3d(50, 50, 50);
  options.voxel_mm = 2;
  options.margin_mm = 0.5;
  return options;
}

// Turntable tilted so the camera looks down on the sphere at about 27 degrees.
const TurntableAxis kTiltedAxis{Eigen::Vector3d(0, 0, 500), Eigen::Vector3d(0, -1, -0.5)};

TEST(Carve, ContainsTheSphereAndOctreeEqualsDense) {
  const RigCalibration rig = SmallRig();
  const SphereScene scene;
  const std::vector<CarveView> views = SphereViews(rig, kTiltedAxis, 8, scene);
  const CarveOptions options = SphereCarveOptions();
  CarveStats octree_stats, dense_stats;
  const CarveOctree octree = CarveWithOctree(rig, views, options, &octree_stats);
  const std::vector<VoxelState> dense = CarveDense(rig, views, options, &dense_stats);
  const std::vector<VoxelState> from_octree = octree.ToDense();
  ASSERT_EQ(from_octree.size(), dense.size());
  int64_t differ = 0;
  for (size_t v = 0; v < dense.size(); ++v) differ += from_octree[v] != dense[v] ? 1 : 0;
  EXPECT_EQ(differ, 0);
  EXPECT_EQ(octree_stats.unknown_voxels, dense_stats.unknown_voxels);

  const VoxelGrid& grid = octree.grid();
  std::vector<uint8_t> solid(static_cast<size_t>(grid.NumVoxels()), 0);
  for (int k = 0; k < grid.cells.z(); ++k) {
    for (int j = 0; j < grid.cells.y(); ++j) {
      for (int i = 0; i < grid.cells.x(); ++i) {
        const Eigen::Vector3d centre = grid.Corner(i, j, k) + Eigen::Vector3d::Constant(grid.voxel_mm / 2);
        solid[static_cast<size_t>(grid.Index(i, j, k))] = centre.norm() < scene.radius ? 1 : 0;
      }
    }
  }
  const CarveMetrics metrics = EvaluateCarve(grid, from_octree, SphereSamples(scene.radius, 20000), solid);
  std::printf("sphere, 8 views, 2 mm voxels: %lld unknown voxels (%.0f mm3, sphere %.0f mm3), IoU %.4f, "
              "octree %lld nodes %.3f s, dense %.3f s\n",
              static_cast<long long>(octree_stats.unknown_voxels), metrics.carve_volume_mm3,
              4.0 / 3 * kPi * std::pow(scene.radius, 3), metrics.iou, static_cast<long long>(octree_stats.nodes),
              octree_stats.seconds_carve, dense_stats.seconds_carve);
  EXPECT_EQ(metrics.samples_outside, 0);
  EXPECT_DOUBLE_EQ(metrics.containment, 1.0);
  // Measured 0.756 (the cone under the sphere, hidden in every view, stays): asserted with margin.
  EXPECT_GT(metrics.iou, 0.72);
  EXPECT_LT(octree_stats.nodes, grid.NumVoxels() / 4);

  // Every voxel the surface mesh encloses is a carve voxel: the mesh is the carve's boundary.
  const TriangleMesh surface = CarveSurface(grid, from_octree);
  EXPECT_GT(surface.faces.size(), 0u);
  const std::vector<uint8_t> enclosed = SolidVoxels(grid, surface);
  int64_t mismatch = 0;
  for (size_t v = 0; v < dense.size(); ++v) mismatch += (enclosed[v] != 0) != (from_octree[v] == VoxelState::kUnknown);
  EXPECT_EQ(mismatch, 0);
}

TEST(Carve, MoreMarginCarvesLessAndNoProjectorCarvesLess) {
  const RigCalibration rig = SmallRig();
  const std::vector<CarveView> views = SphereViews(rig, kTiltedAxis, 4, SphereScene());
  CarveOptions options = SphereCarveOptions();
  CarveStats base, wide, camera_only;
  CarveWithOctree(rig, views, options, &base);
  options.margin_mm = 4;
  CarveWithOctree(rig, views, options, &wide);
  options.margin_mm = 0.5;
  options.use_projector = false;
  CarveWithOctree(rig, views, options, &camera_only);
  EXPECT_GT(wide.unknown_voxels, base.unknown_voxels);
  EXPECT_GT(camera_only.unknown_voxels, base.unknown_voxels);
}

// The camera pixels that see a surface point (sphere or wall) inside the projector's image but in its shadow: the
// exact projector-shadow mask of RenderDepth's scene (attached shadow on the sphere, cast shadow on the wall).
cv::Mat RenderShadow(const RigCalibration& rig, const Rigid3d& camera_from_turntable, const SphereScene& scene) {
  const LensModel& camera = rig.camera;
  const Eigen::Vector3d center = camera_from_turntable * Eigen::Vector3d::Zero();
  const Eigen::Vector3d projector_center = Inverse(rig.projector_from_camera).translation;
  cv::Mat shadow(camera.height, camera.width, CV_8UC1, cv::Scalar(0));
  const auto first_hit = [&](const Eigen::Vector3d& origin, const Eigen::Vector3d& d, double* t) {
    const Eigen::Vector3d f = origin - center;
    const double a = d.squaredNorm(), b = f.dot(d), c = f.squaredNorm() - scene.radius * scene.radius;
    const double disc = b * b - a * c;
    if (disc < 0) return false;
    *t = (-b - std::sqrt(disc)) / a;
    return *t > 1e-9;
  };
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      Eigen::Vector3d ray;
      if (!camera.Unproject(Eigen::Vector2d(x, y), &ray)) continue;
      double t = 0;
      const Eigen::Vector3d point = first_hit(Eigen::Vector3d::Zero(), ray, &t) ? t * ray : scene.wall_depth_mm * ray;
      Eigen::Vector2d q;
      if (!rig.projector.Project(rig.projector_from_camera * point, &q) || !rig.projector.InImage(q)) continue;
      double s = 0;
      if (first_hit(projector_center, point - projector_center, &s) && s < 1 - 1e-6) shadow.at<uint8_t>(y, x) = 255;
    }
  }
  return shadow;
}

// Shadow carving with the exact shadow masks: the sphere's attached shadow (where the light grazes the surface:
// the hardest case for the rule) and its cast shadow on the wall. The carve still contains the sphere; it can only
// shrink; the octree and the dense sweep still agree. Without the projector rays of the decoded points (the
// evidence shadow carving overlaps most), the shadows carve more.
TEST(Carve, ShadowCarvingKeepsTheSphere) {
  const RigCalibration rig = SmallRig();
  const SphereScene scene;
  std::vector<CarveView> views = SphereViews(rig, kTiltedAxis, kSanitizedBuild ? 4 : 8, scene);
  int64_t shadow_pixels = 0;
  for (CarveView& view : views) {
    view.shadow = RenderShadow(rig, view.camera_from_turntable, scene);
    shadow_pixels += cv::countNonZero(view.shadow);
  }
  ASSERT_GT(shadow_pixels, 1000);
  const VoxelGrid grid = MakeVoxelGrid(SphereCarveOptions());
  std::vector<uint8_t> solid(static_cast<size_t>(grid.NumVoxels()), 0);
  for (int k = 0; k < grid.cells.z(); ++k) {
    for (int j = 0; j < grid.cells.y(); ++j) {
      for (int i = 0; i < grid.cells.x(); ++i) {
        const Eigen::Vector3d centre = grid.Corner(i, j, k) + Eigen::Vector3d::Constant(grid.voxel_mm / 2);
        solid[static_cast<size_t>(grid.Index(i, j, k))] = centre.norm() < scene.radius ? 1 : 0;
      }
    }
  }
  const std::vector<Eigen::Vector3d> samples = SphereSamples(scene.radius, 20000);
  for (const bool projector : {true, false}) {
    CarveOptions options = SphereCarveOptions();
    options.use_projector = projector;
    CarveStats base_stats, shadow_stats, dense_stats;
    const std::vector<VoxelState> base = CarveWithOctree(rig, views, options, &base_stats).ToDense();
    options.shadow_carving = true;
    const std::vector<VoxelState> carved = CarveWithOctree(rig, views, options, &shadow_stats).ToDense();
    const std::vector<VoxelState> dense = CarveDense(rig, views, options, &dense_stats);
    const CarveMetrics without = EvaluateCarve(grid, base, samples, solid);
    const CarveMetrics with = EvaluateCarve(grid, carved, samples, solid);
    std::printf("sphere, %zu views, projector rays %s: without shadow carving %lld voxels, IoU %.4f; with it "
                "(%lld shadow pixels, %lld carve further) %lld voxels, IoU %.4f, containment %.4f %%, shadow walks "
                "%.3f s\n",
                views.size(), projector ? "on" : "off", static_cast<long long>(base_stats.unknown_voxels),
                without.iou, static_cast<long long>(shadow_stats.shadow_pixels),
                static_cast<long long>(shadow_stats.shadow_carving_pixels),
                static_cast<long long>(shadow_stats.unknown_voxels), with.iou, 100 * with.containment,
                shadow_stats.seconds_shadow);
    EXPECT_EQ(with.samples_outside, 0) << "projector rays " << projector;
    EXPECT_LE(shadow_stats.unknown_voxels, base_stats.unknown_voxels);
    EXPECT_GE(with.iou, without.iou);
    EXPECT_EQ(shadow_stats.shadow_pixels, shadow_pixels);
    int64_t differ = 0;
    for (size_t v = 0; v < dense.size(); ++v) differ += carved[v] != dense[v] ? 1 : 0;
    EXPECT_EQ(differ, 0);
    for (size_t v = 0; v < base.size(); ++v) {
      if (base[v] == VoxelState::kEmpty) {
        ASSERT_EQ(carved[v], VoxelState::kEmpty) << "voxel " << v;
      }
    }
  }
  // A shadow mask of another size names the view.
  CarveView small = views[0];
  small.view = 5;
  small.shadow = cv::Mat(10, 10, CV_8UC1, cv::Scalar(0));
  CarveOptions options = SphereCarveOptions();
  options.shadow_carving = true;
  EXPECT_THAT(InputErrorText([&] { CarveWithOctree(rig, {small}, options); }),
              HasSubstr("view 5: its shadow mask is not a 320x256 8-bit image"));
}

// The shadow mask: dark under white (white - black below 0.03 of full scale), not decoded, eroded by a pixel; a
// saturated white is never dark; frames of another size are an InputError naming the view.
TEST(ProjectorShadowMask, DarkUndecodedAndEroded) {
  cv::Mat black(40, 60, CV_8UC1, cv::Scalar(20)), white(40, 60, CV_8UC1, cv::Scalar(200));
  white(cv::Rect(10, 10, 20, 20)).setTo(24);  // a shadow: 4 / 255 above black
  white.at<uint8_t>(5, 50) = 22;              // one dark pixel alone: eroded away
  cv::Mat depth(40, 60, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  depth.at<float>(20, 20) = 500;  // decoded inside the shadow: lit
  const cv::Mat mask = ProjectorShadowMask(white, black, depth, ProjectorShadowOptions(), "view 2");
  ASSERT_EQ(mask.type(), CV_8UC1);
  EXPECT_EQ(mask.at<uint8_t>(15, 15), 255);
  EXPECT_EQ(mask.at<uint8_t>(10, 10), 0);   // the shadow's border, eroded
  EXPECT_EQ(mask.at<uint8_t>(20, 20), 0);   // decoded
  EXPECT_EQ(mask.at<uint8_t>(21, 21), 0);   // next to the decoded pixel, eroded
  EXPECT_EQ(mask.at<uint8_t>(5, 50), 0);
  EXPECT_EQ(mask.at<uint8_t>(35, 50), 0);   // lit
  // 18 x 18 inside the eroded square, less the 3 x 3 around the decoded pixel.
  EXPECT_EQ(cv::countNonZero(mask), 18 * 18 - 9);
  cv::Mat saturated = white.clone();
  saturated.setTo(255);
  cv::Mat saturated_black = black.clone();
  saturated_black.setTo(253);
  EXPECT_EQ(cv::countNonZero(ProjectorShadowMask(saturated, saturated_black, depth, ProjectorShadowOptions(), "v")),
            0);
  EXPECT_THAT(InputErrorText([&] {
                ProjectorShadowMask(white, cv::Mat(10, 10, CV_8UC1, cv::Scalar(0)), depth, ProjectorShadowOptions(),
                                    "view 2");
              }),
              HasSubstr("view 2: its black frame differs in size or type from its white frame"));
}

TEST(Carve, BadInput) {
  const RigCalibration rig = SmallRig();
  std::vector<CarveView> views = SphereViews(rig, kTiltedAxis, 2, SphereScene());
  const CarveOptions options = SphereCarveOptions();
  // A view without decoded pixels is left out (with a warning); the others still carve.
  CarveView blank = views[0];
  blank.view = 7;
  blank.depth = cv::Mat(views[0].depth.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  CarveStats with_blank, without;
  CarveWithOctree(rig, {views[0], views[1], blank}, options, &with_blank);
  CarveWithOctree(rig, {views[0], views[1]}, options, &without);
  EXPECT_EQ(with_blank.unknown_voxels, without.unknown_voxels);
  EXPECT_THAT(InputErrorText([&] { CarveWithOctree(rig, {blank}, options); }),
              HasSubstr("none of the 1 views has a decoded pixel"));
  EXPECT_THAT(InputErrorText([&] { CarveWithOctree(rig, {}, options); }), HasSubstr("no views"));
  CarveView small = views[0];
  small.view = 3;
  small.depth = cv::Mat(10, 10, CV_32FC1, cv::Scalar(500));
  EXPECT_THAT(InputErrorText([&] { CarveWithOctree(rig, {small}, options); }),
              HasSubstr("view 3: its depth map is not a 320x256 float image"));
  CarveOptions fine = options;
  fine.voxel_mm = 0.01;
  EXPECT_THAT(InputErrorText([&] { CarveWithOctree(rig, views, fine); }), HasSubstr("more than 2^max_depth"));
}

// Background masks alone (no decoded pixel): every pixel whose centre ray misses the sphere by more than a pixel
// is background, so the carve is a visual hull; it contains the sphere and is looser than the depth maps' carve.
// A background flag on a pixel whose decoded point lies in the box is ignored (the decode wins).
TEST(Carve, BackgroundMasksCarveWholeRays) {
  const RigCalibration rig = SmallRig();
  const SphereScene scene;
  const std::vector<CarveView> decoded = SphereViews(rig, kTiltedAxis, 8, scene);
  std::vector<CarveView> masked = decoded;
  for (CarveView& view : masked) {
    const Eigen::Vector3d centre = view.camera_from_turntable * Eigen::Vector3d::Zero();
    view.background = cv::Mat(rig.camera.height, rig.camera.width, CV_8UC1, cv::Scalar(0));
    for (int y = 0; y < rig.camera.height; ++y) {
      for (int x = 0; x < rig.camera.width; ++x) {
        Eigen::Vector3d ray;
        if (!rig.camera.Unproject(Eigen::Vector2d(x, y), &ray)) continue;
        const Eigen::Vector3d d = ray.normalized();
        const double miss = (centre - centre.dot(d) * d).norm() - scene.radius;  // ray-to-sphere distance, mm
        const double pixel_mm = 2 * centre.z() / rig.camera.fx;                   // two pixels at the sphere
        if (miss > pixel_mm) view.background.at<uint8_t>(y, x) = 255;
      }
    }
    view.depth = cv::Mat(view.depth.size(), CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  }
  const CarveOptions options = SphereCarveOptions();
  CarveStats hull_stats, depth_stats;
  const CarveOctree hull = CarveWithOctree(rig, masked, options, &hull_stats);
  CarveWithOctree(rig, decoded, options, &depth_stats);
  EXPECT_EQ(hull_stats.decoded_pixels, 0);
  EXPECT_GT(hull_stats.background_pixels, 0);
  const CarveMetrics metrics =
      EvaluateCarve(hull.grid(), hull.ToDense(), SphereSamples(scene.radius, 20000),
                    std::vector<uint8_t>(static_cast<size_t>(hull.grid().NumVoxels()), 0));
  EXPECT_EQ(metrics.samples_outside, 0);
  EXPECT_GT(hull_stats.unknown_voxels, depth_stats.unknown_voxels);
  // The sphere's volume is 113 cm3; the hull of 8 views holds it and the box (1000 cm3) is mostly carved.
  EXPECT_LT(hull_stats.unknown_volume_mm3, 400e3);

  // Flags on pixels that decoded a point of the sphere (inside the box) are ignored; those on the wall (beyond
  // the box) carve their whole ray, which the wall's decoded depth did already: the same carve.
  std::vector<CarveView> contradicted = decoded;
  for (CarveView& view : contradicted) view.background = (view.depth == view.depth);  // 255 where decoded
  CarveStats contradicted_stats;
  CarveWithOctree(rig, contradicted, options, &contradicted_stats);
  EXPECT_EQ(contradicted_stats.unknown_voxels, depth_stats.unknown_voxels);
  EXPECT_GT(contradicted_stats.background_pixels, 0);
  EXPECT_EQ(contradicted_stats.decoded_pixels, depth_stats.decoded_pixels);

  CarveView bad = decoded[0];
  bad.view = 5;
  bad.background = cv::Mat(10, 10, CV_8UC1, cv::Scalar(0));
  EXPECT_THAT(InputErrorText([&] { CarveWithOctree(rig, {bad}, options); }),
              HasSubstr("view 5: its background mask is not a 320x256 8-bit image"));
}

TEST(EvaluateCarve, IouOfTwoBoxesIsExact) {
  // Grid of 1 mm voxels over [0, 20]^3; the carve is [2, 12]^3 (voxel-aligned), the solid a closed box mesh
  // [4, 14] x [2, 12] x [2, 12]: intersection 8 x 10 x 10 = 800, union 2 x 1000 - 800 = 1200.
  CarveOptions options;
  options.box_min_mm = Eigen::Vector3d::Zero();
  options.box_max_mm = Eigen::Vector3d::Constant(20);
  options.voxel_mm = 1;
  const VoxelGrid grid = MakeVoxelGrid(options);
  std::vector<VoxelState> states(static_cast<size_t>(grid.NumVoxels()), VoxelState::kEmpty);
  for (int k = 2; k < 12; ++k) {
    for (int j = 2; j < 12; ++j) {
      for (int i = 2; i < 12; ++i) states[static_cast<size_t>(grid.Index(i, j, k))] = VoxelState::kUnknown;
    }
  }
  // The closed box mesh from its own carve surface, shifted by 2 mm in x.
  TriangleMesh box = CarveSurface(grid, states);
  box.Transform(Rigid3d(Eigen::Matrix3d::Identity(), Eigen::Vector3d(2, 0, 0)));
  const std::vector<uint8_t> solid = SolidVoxels(grid, box);
  const std::vector<Eigen::Vector3d> inside_samples{Eigen::Vector3d(5, 5, 5), Eigen::Vector3d(11.9, 2.1, 3)};
  const std::vector<Eigen::Vector3d> with_outside{Eigen::Vector3d(5, 5, 5), Eigen::Vector3d(13, 5, 5)};
  const CarveMetrics metrics = EvaluateCarve(grid, states, inside_samples, solid);
  EXPECT_DOUBLE_EQ(metrics.iou, 800.0 / 1200.0);
  EXPECT_DOUBLE_EQ(metrics.carve_volume_mm3, 1000);
  EXPECT_DOUBLE_EQ(metrics.solid_volume_mm3, 1000);
  EXPECT_DOUBLE_EQ(metrics.containment, 1.0);
  EXPECT_DOUBLE_EQ(EvaluateCarve(grid, states, with_outside, solid).containment, 0.5);
  // The box's surface: 6 faces of 10 x 10 voxel faces, 2 triangles each.
  EXPECT_EQ(box.faces.size(), 6u * 100 * 2);
}

TEST(EvaluateModel, ShiftedSphereHasKnownDistances) {
  // Two concentric spheres' surfaces (tessellated finely): every distance is the radius difference.
  const auto sphere = [](double radius) {
    TriangleMesh mesh;
    const int stacks = 90, slices = 180;
    for (int i = 0; i <= stacks; ++i) {
      for (int j = 0; j < slices; ++j) {
        const double polar = kPi * i / stacks, azimuth = 2 * kPi * j / slices;
        mesh.vertices.push_back(radius * Eigen::Vector3d(std::sin(polar) * std::cos(azimuth),
                                                         std::sin(polar) * std::sin(azimuth), std::cos(polar)));
      }
    }
    for (int i = 0; i < stacks; ++i) {
      for (int j = 0; j < slices; ++j) {
        const int a = i * slices + j, b = i * slices + (j + 1) % slices;
        mesh.faces.emplace_back(a, b, a + slices);
        mesh.faces.emplace_back(b, b + slices, a + slices);
      }
    }
    return mesh;
  };
  const TriangleMesh truth = sphere(20), model = sphere(20.1);
  ModelEvaluationOptions options;
  options.sample_spacing_mm = 0.5;
  const ModelMetrics metrics = EvaluateModel(model, truth, {}, options);
  std::printf("spheres 20 / 20.1 mm: accuracy %.4f, completeness %.4f, F %.4f\n", metrics.accuracy.mean_mm,
              metrics.completeness.mean_mm, metrics.fscore);
  // Point-to-triangle distances: only the tessellations' chord error, r (1 - cos(pi / 180)) < 0.004 mm, differs.
  EXPECT_NEAR(metrics.accuracy.mean_mm, 0.1, 0.005);
  EXPECT_NEAR(metrics.completeness.mean_mm, 0.1, 0.005);
  EXPECT_NEAR(metrics.chamfer_mm, 0.1, 0.005);
  EXPECT_GT(metrics.fscore, 0.95);  // tau 0.25 > 0.1 + sampling
  options.tau_mm = 0.05;
  EXPECT_LT(EvaluateModel(model, truth, {}, options).fscore, 0.05);  // nothing within 0.05 mm
  EXPECT_THAT(InputErrorText([&] { EvaluateModel(TriangleMesh(), truth, {}, options); }),
              HasSubstr("the model has no surface"));
}

TEST(PointIndex, MatchesBruteForce) {
  std::uniform_real_distribution<double> uniform(-10, 10);
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < 2000; ++i) points.emplace_back(uniform(TestRng()), uniform(TestRng()), uniform(TestRng()));
  const PointIndex index(points);
  for (int q = 0; q < 500; ++q) {
    const Eigen::Vector3d query(uniform(TestRng()) * 1.2, uniform(TestRng()) * 1.2, uniform(TestRng()) * 1.2);
    double best = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& p : points) best = std::min(best, (p - query).norm());
    double found = -1;
    const int n = index.Nearest(query, 5, &found);
    if (best <= 5) {
      ASSERT_GE(n, 0);
      EXPECT_DOUBLE_EQ(found, best);
      EXPECT_DOUBLE_EQ((points[static_cast<size_t>(n)] - query).norm(), best);
    } else {
      EXPECT_EQ(n, -1);
    }
  }
}

}  // namespace
}  // namespace stria
