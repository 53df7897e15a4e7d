// Turntable-axis calibration against the truth: the closed-form fit on exact and noisy board poses, and the whole
// path on a simulated board standing on a tilted turntable (render -> find the board -> solvePnP -> fit),
// compared with the simulator's true axis (angle error in degrees, axis point error in mm across the axis).
#include "calib/turntable_axis.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "capture/session.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "sim/turntable.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

using ::testing::HasSubstr;

constexpr double kPi = 3.14159265358979323846;

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / kPi;
}

// Distance of `point` from the line through `line_point` along `direction`.
double DistanceFromAxis(const Eigen::Vector3d& point, const TurntableAxis& axis) {
  const Eigen::Vector3d u = axis.direction.normalized();
  const Eigen::Vector3d offset = point - axis.point_mm;
  return (offset - offset.dot(u) * u).norm();
}

const TurntableAxis kTiltedAxis{Eigen::Vector3d(10, 20, 520), Eigen::Vector3d(0.05, -1, -0.4)};

std::vector<TurntableViewFit> PosesOnAxis(const TurntableAxis& axis, const Rigid3d& turntable_from_board,
                                          const std::vector<double>& angles, double noise_deg, double noise_mm) {
  std::mt19937_64 rng(kTestSeed);
  std::normal_distribution<double> normal;
  std::vector<TurntableViewFit> views;
  for (size_t k = 0; k < angles.size(); ++k) {
    TurntableViewFit view;
    view.view = static_cast<int>(k);
    view.used = true;
    view.recorded_deg = angles[k];
    Rigid3d pose = CameraFromTurntable(axis, angles[k]) * turntable_from_board;
    // Draws sequenced, last coordinate first (the order GCC gave the unsequenced arguments these were measured with).
    const double tz = normal(rng), ty = normal(rng), tx = normal(rng);
    const Eigen::Vector3d tilt(tx, ty, tz);
    pose.rotation = AxisAngle(tilt.normalized(), noise_deg * kPi / 180 * tilt.norm() / std::sqrt(3.0)) * pose.rotation;
    const double sz = normal(rng), sy = normal(rng), sx = normal(rng);
    pose.translation += noise_mm / std::sqrt(3.0) * Eigen::Vector3d(sx, sy, sz);
    view.camera_from_board = pose;
    views.push_back(view);
  }
  return views;
}

const std::vector<double> kAngles{-60, -45, -30, -15, 0, 15, 30, 45, 60};

TEST(FitTurntableAxis, ExactPosesGiveTheAxis) {
  const ChessboardSpec board;
  SimSceneOptions scene;
  const Rigid3d on_table = StandingBoard(scene, 20);
  const TurntableAxisFit fit = FitTurntableAxis(PosesOnAxis(kTiltedAxis, on_table, kAngles, 0, 0),
                                                board.Corners(), TurntableAxisOptions(), "test");
  EXPECT_LT(AngleBetweenDeg(fit.axis.direction, kTiltedAxis.direction), 1e-6);  // same sign too
  EXPECT_LT(DistanceFromAxis(fit.axis.point_mm, kTiltedAxis), 1e-6);
  EXPECT_EQ(fit.used_views, 9);
  EXPECT_EQ(fit.pairs, 36);
  for (size_t k = 0; k < kAngles.size(); ++k) EXPECT_NEAR(fit.views[k].angle_deg, kAngles[k] + 60, 1e-6);
  EXPECT_LT(fit.rotation_rms_deg, 1e-6);
  EXPECT_LT(fit.translation_rms_mm, 1e-6);
  // The recorded angles set the sign: recorded in the opposite sense, the axis flips.
  std::vector<TurntableViewFit> reversed = PosesOnAxis(kTiltedAxis, on_table, kAngles, 0, 0);
  for (TurntableViewFit& view : reversed) view.recorded_deg = -view.recorded_deg;
  const TurntableAxisFit flipped = FitTurntableAxis(reversed, board.Corners(), TurntableAxisOptions(), "test");
  EXPECT_LT(AngleBetweenDeg(flipped.axis.direction, -kTiltedAxis.direction), 1e-6);
}

TEST(FitTurntableAxis, NoisyPosesStayWithinTheirUncertainty) {
  const ChessboardSpec board;
  SimSceneOptions scene;
  // 0.05 deg and 0.2 mm of pose noise, about what solvePnP gives at 500 mm.
  const TurntableAxisFit fit = FitTurntableAxis(PosesOnAxis(kTiltedAxis, StandingBoard(scene, 20), kAngles, 0.05, 0.2),
                                                board.Corners(), TurntableAxisOptions(), "test");
  const double direction_error = AngleBetweenDeg(fit.axis.direction, kTiltedAxis.direction);
  const double point_error = DistanceFromAxis(fit.axis.point_mm, kTiltedAxis);
  std::printf("noisy poses: direction error %.4f deg (sigma %.4f), point error %.3f mm (sigma %.3f), "
              "residuals %.4f deg %.3f mm\n",
              direction_error, fit.direction_sigma_deg, point_error, fit.point_sigma_mm, fit.rotation_rms_deg,
              fit.translation_rms_mm);
  EXPECT_LT(direction_error, 0.1);
  EXPECT_LT(point_error, 0.5);
  EXPECT_GT(fit.direction_sigma_deg, 0);
  EXPECT_LT(direction_error, 4 * fit.direction_sigma_deg + 0.01);
  EXPECT_GT(fit.rotation_rms_deg, 0.01);
}

TEST(FitTurntableAxis, BadInput) {
  const ChessboardSpec board;
  SimSceneOptions scene;
  std::vector<TurntableViewFit> views = PosesOnAxis(kTiltedAxis, StandingBoard(scene, 20), kAngles, 0, 0);
  for (size_t k = 2; k < views.size(); ++k) {
    views[k].used = false;
    views[k].reason = "board not found";
  }
  EXPECT_THAT(InputErrorText([&] { FitTurntableAxis(views, board.Corners(), TurntableAxisOptions(), "S"); }),
              HasSubstr("S: only 2 views give a board pose; the turntable axis needs 3\n  view 2: board not found"));
  const std::vector<TurntableViewFit> still =
      PosesOnAxis(kTiltedAxis, StandingBoard(scene, 20), {0, 1, 2, 3}, 0, 0);
  EXPECT_THAT(InputErrorText([&] { FitTurntableAxis(still, board.Corners(), TurntableAxisOptions(), "S"); }),
              HasSubstr("no two views are turned by 5 degrees or more"));
}

// The whole path on the simulated rig (half-size rig, 640x512 camera, 1 % noise): a 9x7 board of 20 mm squares
// standing 20 mm before a tilted axis, 9 views from -60 to +60 degrees.
TEST(CalibrateTurntableAxis, SimulatedBoardGivesTheTrueAxis) {
  const std::string folder = MakeTestFolder();
  SimRigOptions options;
  options.rig = ScaledSimCalibration(0.5);
  options.scene.turntable_point_mm = kTiltedAxis.point_mm;
  options.scene.turntable_axis = kTiltedAxis.direction;
  GrayCodeOptions code;
  code.projector_width = options.rig.projector.width;
  code.projector_height = options.rig.projector.height;
  // Only the white frame is used: a short sequence (white, black, the column code's top bit) keeps the test fast.
  code.rows = false;
  code.inverses = false;
  code.lowest_bit = GrayBitsFor(code.projector_width) - 1;
  TurntableBoardSimOptions board_views;
#ifdef STRIA_SANITIZED_BUILD
  board_views.views = 5;
  board_views.step_deg = 30;
#endif
  SimulateTurntableBoardSession(options, board_views, ToSpec(code), folder + "/board");
  const TurntableAxis truth = ReadTurntableAxisFile(folder + "/board/ground_truth/turntable_axis.yaml");
  EXPECT_LT(AngleBetweenDeg(truth.direction, kTiltedAxis.direction), 1e-9);

  const ChessboardSpec board;  // 9x7, 20 mm: the simulator's default board
  const TurntableAxisFit fit = CalibrateTurntableAxis(folder + "/board", options.rig, board, TurntableAxisOptions());
  std::printf("%s\n", fit.BriefReport().c_str());
  const double direction_error = AngleBetweenDeg(fit.axis.direction, truth.direction);
  const double point_error = DistanceFromAxis(fit.axis.point_mm, truth);
  std::printf("against the true axis: direction %.4f deg, point %.3f mm across the axis\n", direction_error,
              point_error);
  EXPECT_EQ(fit.used_views, board_views.views);
  EXPECT_LT(direction_error, 0.1);
  EXPECT_LT(point_error, 0.5);
  for (const TurntableViewFit& view : fit.views) {
    EXPECT_NEAR(view.angle_deg, view.recorded_deg - board_views.first_deg, 0.05) << "view " << view.view;
  }

  // axis.yaml round trip; its `turntable` key is the session's.
  WriteTurntableAxisFile(folder + "/axis.yaml", fit);
  const TurntableAxis read = ReadTurntableAxisFile(folder + "/axis.yaml");
  EXPECT_LT((read.point_mm - fit.axis.point_mm).norm(), 1e-9);
  EXPECT_LT(AngleBetweenDeg(read.direction, fit.axis.direction), 1e-9);

  // Applied to a session, the axis becomes its `turntable` key.
  ApplyTurntableAxis(folder + "/board", fit.axis);
  const SessionManifest applied = Session::Open(folder + "/board").manifest();
  ASSERT_TRUE(applied.turntable.known);
  EXPECT_LT((Eigen::Vector3d(applied.turntable.point_mm[0], applied.turntable.point_mm[1],
                             applied.turntable.point_mm[2]) - fit.axis.point_mm).norm(), 1e-9);
  EXPECT_THAT(InputErrorText([&] { ApplyTurntableAxis(folder + "/nowhere", fit.axis); }),
              HasSubstr("session folder does not exist"));

  WriteFileAtomic(folder + "/bad.yaml", "turntable: {point_x_mm: 1}\n");
  EXPECT_THAT(InputErrorText([&] { ReadTurntableAxisFile(folder + "/bad.yaml"); }),
              HasSubstr("bad.yaml: key 'turntable.point_y_mm' is missing or not a number"));
}

}  // namespace
}  // namespace stria
