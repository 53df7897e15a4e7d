// Registration against the truth of a turntable: free 6-DOF ICP against the turntable-constrained refinement
// (RegistrationModel::kTurntable) on the same clouds and the same perturbed start (docs/fusion.md,
// *Registration*). The scene is fuse_test's 0.4-scale bunny (12 views, 0.05 mm depth noise); each view's cloud is
// carried into a virtual camera frame in which the true poses are exactly a turntable's (the simulated views put
// the bunny's bounding-box centre on the optical axis, so their own poses are not).
#include "fuse/cloud_ops.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "fuse/fuse_test_scene.h"
#include "geometry/random_draw.h"
#include "geometry/turntable.h"
#include "util/error.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;

double RotationErrorDeg(const Rigid3d& a, const Rigid3d& b) {
  const Eigen::AngleAxisd delta(a.rotation * b.rotation.transpose());
  return std::abs(delta.angle()) * 180 / kPi;
}

// The worst displacement a pose error causes over the object (a 60 mm ball about the turntable origin), mm.
double PoseErrorMm(const Rigid3d& estimate, const Rigid3d& truth) {
  double worst = 0;
  for (int axis = 0; axis < 3; ++axis) {
    for (double sign : {-1.0, 1.0}) {
      const Eigen::Vector3d q = sign * 60 * Eigen::Vector3d::Unit(axis);
      worst = std::max(worst, (estimate * q - truth * q).norm());
    }
  }
  return worst;
}

struct TurntableClouds {
  TurntableAxis axis;                  // the true axis (camera frame)
  std::vector<double> angles_deg;      // the true angles
  std::vector<Rigid3d> truth;          // CameraFromTurntable(axis, angle)
  std::vector<OrientedCloud> clouds;   // in each view's virtual camera frame
};

const TurntableClouds& Clouds() {
  static const TurntableClouds clouds = [] {
    TurntableSceneOptions options;
    options.work_folder = MakeTestFolder() + "/scene";
    const TurntableScene scene = MakeTurntableScene(options);
    TurntableClouds out;
    // An axis like the scene's: the first view's turntable z through (0, 0, 500); each view's angle from its
    // rotation (the virtual camera frame absorbs whatever the scene's pose differs from the turntable's by).
    out.axis = TurntableAxis{Eigen::Vector3d(0, 0, options.distance_mm),
                             scene.views[0].camera_from_turntable.rotation.col(2)};
    const Eigen::Matrix3d r0 = CameraFromTurntable(out.axis, 0).rotation;
    for (const FuseView& view : scene.views) {
      const Eigen::Matrix3d turn = r0.transpose() * view.camera_from_turntable.rotation;
      const double angle = std::atan2(turn(1, 0), turn(0, 0)) * 180 / kPi;
      const Rigid3d truth = CameraFromTurntable(out.axis, angle);
      const OrientedCloud cloud = FilterView(view.points, view.confidence, view.camera_from_turntable,
                                             Eigen::Vector3d::Constant(-60), Eigen::Vector3d::Constant(60), {})
                                      .cloud;
      // virtual camera <- camera: the turntable frame's points stay where they are.
      out.clouds.push_back(TransformCloud(cloud, truth * Inverse(view.camera_from_turntable)));
      out.angles_deg.push_back(angle);
      out.truth.push_back(truth);
    }
    return out;
  }();
  return clouds;
}

struct PoseErrors {
  double worst_deg = 0, worst_mm = 0;                    // against the true poses
  double relative_worst_deg = 0, relative_worst_mm = 0;  // of each view relative to view 0 (gauge free)
};

PoseErrors Errors(const std::vector<Rigid3d>& poses, const std::vector<Rigid3d>& truth) {
  PoseErrors e;
  for (size_t k = 0; k < poses.size(); ++k) {
    e.worst_deg = std::max(e.worst_deg, RotationErrorDeg(poses[k], truth[k]));
    e.worst_mm = std::max(e.worst_mm, PoseErrorMm(poses[k], truth[k]));
    if (k == 0) continue;
    // camera_k_from_camera_0 applied to view 0's object: compare as poses of the turntable frame.
    const Rigid3d relative = poses[k] * Inverse(poses[0]) * truth[0];
    e.relative_worst_deg = std::max(e.relative_worst_deg, RotationErrorDeg(relative, truth[k]));
    e.relative_worst_mm = std::max(e.relative_worst_mm, PoseErrorMm(relative, truth[k]));
  }
  return e;
}

RegisterOptions TestOptions(RegistrationModel model) {
  RegisterOptions options;
  options.leaf_mm = 2.0;  // as fuse_test, for speed
  options.model = model;
  return options;
}

// The check: the turntable axis off by 1 deg (direction) and 1 mm (its point, across the axis), every view
// but the reference off by 1 deg in angle. Both refinements start from the same poses; the turntable's recovers
// the axis itself (ICP holds the reference view's pose, which the wrong axis has moved too).
TEST(RegisterTurntable, RecoversAPerturbedAxisAndAnglesAtLeastAsWellAsIcp) {
  const TurntableClouds& data = Clouds();
  std::mt19937_64& rng = TestRng();
  std::normal_distribution<double> normal(0.0, 1.0);
  const Eigen::Vector3d u = data.axis.direction.normalized();
  const Eigen::Vector3d across = DrawVector3(normal, rng).cross(u).normalized();  // perpendicular to u
  TurntableAxis perturbed;
  perturbed.direction = AxisAngle(across, kPi / 180) * u;
  const Eigen::Vector3d shift = DrawVector3(normal, rng).cross(u).normalized();
  perturbed.point_mm = data.axis.point_mm + shift;
  std::vector<Rigid3d> initial;
  for (size_t k = 0; k < data.truth.size(); ++k) {
    const double error = k == 0 ? 0.0 : (normal(rng) > 0 ? 1.0 : -1.0);
    initial.push_back(CameraFromTurntable(perturbed, data.angles_deg[k] + error));
  }
  const PoseErrors start = Errors(initial, data.truth);

  const auto time = [](const auto& run) {
    const auto t0 = std::chrono::steady_clock::now();
    auto result = run();
    return std::make_pair(result, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  };
  RegisterOptions icp_options = TestOptions(RegistrationModel::kIcp);
  if (kSanitizedBuild) icp_options.rounds = 3;  // CI's sanitizer budget; ICP only gets worse, the asserts stay
  const auto [icp, icp_seconds] = time([&] { return RegisterViews(data.clouds, initial, icp_options); });
  const auto [turntable, turntable_seconds] =
      time([&] { return RegisterViews(data.clouds, initial, TestOptions(RegistrationModel::kTurntable)); });
  const PoseErrors e_icp = Errors(icp.camera_from_turntable, data.truth);
  const PoseErrors e_tt = Errors(turntable.camera_from_turntable, data.truth);
  const double direction_error =
      std::acos(std::clamp(turntable.axis.direction.normalized().dot(u), -1.0, 1.0)) * 180 / kPi;
  const Eigen::Vector3d off = turntable.axis.point_mm - data.axis.point_mm;
  const double point_error = (off - off.dot(u) * u).norm();
  double worst_angle = 0;
  for (size_t k = 0; k < data.truth.size(); ++k) {
    worst_angle = std::max(worst_angle,
                           std::abs(std::remainder(turntable.turntable_deg[k] - data.angles_deg[k], 360.0)));
  }
  std::printf("start: worst %.3f deg / %.3f mm (relative to view 0: %.3f deg / %.3f mm)\n", start.worst_deg,
              start.worst_mm, start.relative_worst_deg, start.relative_worst_mm);
  std::printf("ICP: worst %.4f deg / %.4f mm; relative to view 0 %.4f deg / %.4f mm (%d rounds, %.1f s)\n",
              e_icp.worst_deg, e_icp.worst_mm, e_icp.relative_worst_deg, e_icp.relative_worst_mm, icp.rounds_run,
              icp_seconds);
  std::printf("turntable: worst %.4f deg / %.4f mm; relative to view 0 %.4f deg / %.4f mm (%d rounds, %.1f s); "
              "axis direction %.4f deg, point %.4f mm across the axis, worst angle %.4f deg\n",
              e_tt.worst_deg, e_tt.worst_mm, e_tt.relative_worst_deg, e_tt.relative_worst_mm, turntable.rounds_run,
              turntable_seconds, direction_error, point_error, worst_angle);
  ASSERT_EQ(turntable.turntable_deg.size(), data.truth.size());
  EXPECT_LT(direction_error, 0.1);  // from 1 deg
  EXPECT_LT(point_error, 0.3);      // from 1 mm
  EXPECT_LT(worst_angle, 0.1);      // from 1 deg
  EXPECT_LT(e_tt.worst_mm, 0.4);
  EXPECT_LE(e_tt.worst_mm, e_icp.worst_mm);
  EXPECT_LE(e_tt.relative_worst_mm, 1.2 * e_icp.relative_worst_mm + 0.02);
  for (size_t k = 0; k < data.truth.size(); ++k) {
    // The refined poses are a turntable's.
    EXPECT_LT(RotationErrorDeg(turntable.camera_from_turntable[k],
                               CameraFromTurntable(turntable.axis, turntable.turntable_deg[k])),
              1e-9);
  }
}

// Exact poses stay (no drift from the truth), and a view that shares nothing with the others is an InputError.
TEST(RegisterTurntable, ExactPosesStayAndNoOverlapIsAnError) {
  const TurntableClouds& data = Clouds();
  const RegisterResult exact = RegisterViews(data.clouds, data.truth, TestOptions(RegistrationModel::kTurntable));
  const PoseErrors e = Errors(exact.camera_from_turntable, data.truth);
  std::printf("from the exact poses: worst %.4f deg / %.4f mm\n", e.worst_deg, e.worst_mm);
  EXPECT_LT(e.worst_mm, 0.2);
  std::vector<OrientedCloud> apart = {data.clouds[0], data.clouds[0]};
  for (Eigen::Vector3f& p : apart[1].points) p += Eigen::Vector3f(500, 0, 0);
  EXPECT_THAT(InputErrorText([&] {
                RegisterViews(apart, {data.truth[0], data.truth[0]}, TestOptions(RegistrationModel::kTurntable));
              }),
              ::testing::HasSubstr("share no points"));
}

}  // namespace
}  // namespace stria
