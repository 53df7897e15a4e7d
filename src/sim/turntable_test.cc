// The turntable session of the simulated rig against independent geometry: the object's mesh in the turntable
// frame, moved by each view's camera_from_turntable, is what each view's truth saw.
#include "sim/turntable.h"

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/core.hpp>

#include "capture/session.h"
#include "geometry/rigid3.h"
#include "pattern/gray_code.h"
#include "sim/bvh.h"
#include "sim/scenes.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

constexpr double kDepthTolMm = 1e-3;  // float maps at 500 mm (~3e-5 mm) and the sphere's 0.01 mm tessellation

TEST(CameraFromTurntable, FrameAndAngle) {
  const TurntableAxis axis{Eigen::Vector3d(10, 20, 500), Eigen::Vector3d(0, -2, 0)};
  const Rigid3d at0 = CameraFromTurntable(axis, 0);
  EXPECT_LT((at0 * Eigen::Vector3d::Zero() - axis.point_mm).norm(), 1e-12);
  EXPECT_LT((at0.Rotate(Eigen::Vector3d::UnitZ()) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);
  EXPECT_LT((at0.Rotate(Eigen::Vector3d::UnitX()) - Eigen::Vector3d::UnitX()).norm(), 1e-12);
  EXPECT_NEAR(at0.rotation.determinant(), 1.0, 1e-12);
  // 90 degrees about "up" (camera -y), right-handed (x turns toward z): a point in front of the axis (toward the
  // camera, -z) moves to +x.
  const Rigid3d at90 = CameraFromTurntable(axis, 90);
  const Eigen::Vector3d front = Inverse(at0) * Eigen::Vector3d(10, 20, 400);
  EXPECT_LT((at90 * front - Eigen::Vector3d(110, 20, 500)).norm(), 1e-9);
}

TEST(SimulateTurntableSession, ViewsSeeTheObjectMeshMovedByTheirPose) {
  const std::string folder = MakeTestFolder();
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.25);
  options.scene.name = "box";
  options.scene.size_mm = 80;
  options.scene.turntable_axis = Eigen::Vector3d(0, -1, -0.3);  // tilted: the camera looks down on the plate
  GrayCodeOptions code;
  code.projector_width = options.rig.projector.width;
  code.projector_height = options.rig.projector.height;
  TurntableSimOptions turntable;
  turntable.views = 3;
  turntable.first_deg = 10;
  SimulateTurntableSession(options, turntable, ToSpec(code), folder);

  const Session session = Session::Open(folder);
  const SessionManifest& manifest = session.manifest();
  EXPECT_EQ(manifest.status, SessionStatus::kComplete);
  EXPECT_EQ(session.Views(), (std::vector<int>{0, 1, 2}));
  ASSERT_TRUE(manifest.turntable.known);
  ASSERT_TRUE(manifest.turntable.has_plate);
  const TurntableAxis axis{Eigen::Vector3d(manifest.turntable.point_mm), Eigen::Vector3d(manifest.turntable.axis)};
  EXPECT_LT((axis.direction - options.scene.turntable_axis).norm(), 1e-12);
  for (const FrameRecord& frame : manifest.frames) {
    EXPECT_DOUBLE_EQ(frame.turntable_deg, 10 + 120.0 * frame.view);
  }

  const TriangleMesh object = ReadMesh(folder + "/ground_truth/object.ply");
  ASSERT_EQ(object.faces.size(), 12u);  // the box's six faces, fanned
  double lowest = 1e9;
  for (const Eigen::Vector3d& vertex : object.vertices) lowest = std::min(lowest, vertex.z());
  EXPECT_NEAR(manifest.turntable.plate_z_mm, lowest, 1e-4);

  const LensModel& camera = options.rig.camera;
  for (int k = 0; k < 3; ++k) {
    const std::string view = folder + "/ground_truth/view_" + std::to_string(k);
    const GroundTruth truth = ReadGroundTruth(view);
    EXPECT_THAT(ReadFile(view + "/camera_from_turntable.yaml"),
                HasSubstr("angle_deg: " + std::to_string(10 + 120 * k)));
    const Rigid3d camera_from_turntable = CameraFromTurntable(axis, 10 + 120.0 * k);
    TriangleMesh moved = object;
    moved.Transform(camera_from_turntable);
    const Bvh bvh(moved);
    int object_pixels = 0, plate_pixels = 0;
    double worst_object = 0, worst_plate = 0;
    for (int y = 0; y < camera.height; ++y) {
      for (int x = 0; x < camera.width; ++x) {
        const int id = truth.surface_id.at<uint16_t>(y, x);
        const double depth = truth.depth.at<float>(y, x);
        if (id == 0 || truth.mixed.at<uint8_t>(y, x)) continue;
        Eigen::Vector3d direction;
        ASSERT_TRUE(camera.Unproject(Eigen::Vector2d(x, y), &direction));
        const Ray ray{Eigen::Vector3d::Zero(), direction};
        if (id <= 6) {  // a face of the box
          const std::optional<TriangleHit> hit = bvh.Intersect(ray, 0, 1e9);
          ASSERT_TRUE(hit) << "view " << k << " pixel " << x << "," << y;
          worst_object = std::max(worst_object, std::abs(hit->t - depth));
          ++object_pixels;
        } else if (id == 7) {  // the plate: z = plate_z in the turntable frame
          const Eigen::Vector3d point = Inverse(camera_from_turntable) * (depth * direction);
          worst_plate = std::max(worst_plate, std::abs(point.z() - manifest.turntable.plate_z_mm));
          ++plate_pixels;
        }
      }
    }
    EXPECT_GT(object_pixels, 3000) << "view " << k;
    EXPECT_GT(plate_pixels, 1000) << "view " << k;
    EXPECT_LT(worst_object, kDepthTolMm) << "view " << k;
    EXPECT_LT(worst_plate, kDepthTolMm) << "view " << k;
  }
}

// The views of a turntable share one hierarchy over the unturned mesh and carry the rays into its frame; the hits
// are those of a hierarchy built over the turned mesh, but for the last bits of t and of the normal.
TEST(BuildScene, TurntableViewsShareTheHierarchyAndHitTheSame) {
  SimSceneOptions options;
  options.name = "bunny";
  options.size_mm = 100;
  options.turntable = true;
  options.turntable_deg = 37;
  const Scene turned = BuildScene(options);
  options.turntable_deg = 157;
  const Scene other = BuildScene(options);
  ASSERT_TRUE(turned.mesh_bvh);
  EXPECT_TRUE(turned.mesh_bvh_moved);
  EXPECT_EQ(turned.mesh_bvh.get(), other.mesh_bvh.get());  // built once
  Scene reference = turned;
  reference.mesh_bvh = std::make_shared<const Bvh>(turned.mesh);
  reference.mesh_bvh_moved = false;
  reference.mesh_bvh_from_scene = Rigid3d();
  const LensModel camera = ScaledSimCalibration(0.25).camera;
  int hits = 0, mesh_hits = 0, mismatched = 0;
  double worst_t = 0, worst_normal = 0;
  for (int y = 0; y < camera.height; ++y) {
    for (int x = 0; x < camera.width; ++x) {
      Eigen::Vector3d direction;
      ASSERT_TRUE(camera.Unproject(Eigen::Vector2d(x, y), &direction));
      const Ray ray{Eigen::Vector3d::Zero(), direction};
      const std::optional<SceneHit> a = turned.Intersect(ray, 0, 1e9), b = reference.Intersect(ray, 0, 1e9);
      EXPECT_EQ(turned.Occluded(ray, 0, 1e9), reference.Occluded(ray, 0, 1e9));
      if (!a || !b || a->surface_id != b->surface_id) {
        mismatched += a.has_value() != b.has_value() || (a && b);
        continue;
      }
      ++hits;
      mesh_hits += a->surface_id == turned.mesh_surface_id;
      worst_t = std::max(worst_t, std::abs(a->t - b->t));
      worst_normal = std::max(worst_normal, (a->normal - b->normal).norm());
    }
  }
  std::printf("shared hierarchy: %d hits (%d on the bunny), %d differ; worst |dt| %.3g, normal %.3g\n", hits,
              mesh_hits, mismatched, worst_t, worst_normal);
  EXPECT_GT(mesh_hits, 3000);
  EXPECT_EQ(mismatched, 0);
  EXPECT_LT(worst_t, 1e-9);       // t in units of a direction of norm ~1: 1e-9 mm at 500 mm
  EXPECT_LT(worst_normal, 1e-6);  // the same face (a different face at an edge would differ by far more)
}

TEST(SimulateTurntableSession, RejectsScenesThatAreNotObjects) {
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.25);
  options.scene.name = "plane";
  GrayCodeOptions code;
  code.projector_width = options.rig.projector.width;
  code.projector_height = options.rig.projector.height;
  const std::string folder = MakeTestFolder();
  EXPECT_THAT(InputErrorText([&] { SimulateTurntableSession(options, {}, ToSpec(code), folder); }),
              HasSubstr("only objects"));
}

}  // namespace
}  // namespace stria
