// The wizard's turntable-axis step against the simulated rig's true axis: the board rendered on the simulated
// turntable, the axis fitted with the rig's calibration, written and applied; the same views replayed from the
// recorded session give the same axis; a ChArUco spec is refused with a message; the board recorded at a station's
// (simulated) turntable gives that turntable's axis.
#include "wizard/turntable_step.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "capture/session.h"
#include "capture/station.h"
#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/test_util.h"

namespace stria {
namespace {

constexpr double kPi = 3.14159265358979323846;

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180 / kPi;
}

double DistanceFromAxis(const Eigen::Vector3d& point, const TurntableAxis& axis) {
  const Eigen::Vector3d u = axis.direction.normalized();
  const Eigen::Vector3d d = point - axis.point_mm;
  return (d - d.dot(u) * u).norm();
}

TEST(TurntableStep, SimulatedBoardGivesTheTrueAxisAndReplays) {
  const std::string folder = MakeTestFolder();
  TurntableStepOptions options;  // 9x7 board of 20 mm, 9 views from -60 to +60 deg, half-size rig
  if (kSanitizedBuild) {
    options.views.views = 5;
    options.views.step_deg = 30;
  }
  const RigCalibration calibration = ScaledSimCalibration(options.sim_scale);
  const TurntableStepResult result =
      RunTurntableStep(calibration, options, folder, folder + "/axis.yaml", "");
  std::printf("%s\n", result.fit.BriefReport().c_str());
  const TurntableAxis truth = ReadTurntableAxisFile(result.session + "/ground_truth/turntable_axis.yaml");
  const double direction_error = AngleBetweenDeg(result.fit.axis.direction, truth.direction);
  const double point_error = DistanceFromAxis(result.fit.axis.point_mm, truth);
  std::printf("against the true axis: direction %.4f deg, point %.4f mm across it\n", direction_error, point_error);
  EXPECT_EQ(result.fit.used_views, options.views.views);
  EXPECT_LT(direction_error, 0.1);
  EXPECT_LT(point_error, 0.5);
  EXPECT_TRUE(result.applied_to.empty());
  const TurntableAxis written = ReadTurntableAxisFile(folder + "/axis.yaml");
  EXPECT_LT((written.point_mm - result.fit.axis.point_mm).norm(), 1e-9);

  // Replayed from the recorded session, and applied to a session (here the board session itself).
  TurntableStepOptions replay = options;
  replay.session = result.session;
  const TurntableStepResult again =
      RunTurntableStep(calibration, replay, folder, folder + "/axis2.yaml", result.session);
  EXPECT_EQ(again.session, result.session);
  EXPECT_LT(AngleBetweenDeg(again.fit.axis.direction, result.fit.axis.direction), 1e-9);
  const SessionManifest applied = Session::Open(result.session).manifest();
  ASSERT_TRUE(applied.turntable.known);
  EXPECT_NEAR(applied.turntable.point_mm[0], again.fit.axis.point_mm.x(), 1e-9);

  TurntableStepOptions charuco = options;
  charuco.board.kind = BoardKind::kCharuco;
  charuco.board.marker_mm = 15;
  EXPECT_THAT(InputErrorText([&] { RunTurntableStep(calibration, charuco, folder, folder + "/axis3.yaml"); }),
              ::testing::HasSubstr("takes a chessboard on the turntable"));
}

// At a station: the board stands on the simulated station's turntable, whose axis the step does not know; each
// view is recorded through the real capture path (fake V4L2 camera, software sync) after the operator's turn, and
// the fitted axis is the station's. An operator who stops early gets the command that records the rest.
TEST(TurntableStep, BoardRecordedAtAStationGivesItsAxis) {
  const std::string folder = MakeTestFolder();
  const RigCalibration calibration = ScaledSimCalibration(0.5);
  const int top_bit = GrayBitsFor(calibration.projector.width) - 1;
  TurntableStepOptions options;
  options.station = ParseStationConfig(
      "camera:\n  kind: sim\n  device: /dev/video0\n  exposure_us: 10000\nprojector:\n  kind: sim\n"
      "sync:\n  policy: software\n  latency_ms: 70\n"
      "sim:\n  scene: board\n  scale: 0.5\n  latency_ms: 60\n  noise: 0.01\n  turntable: true\n"
      "  turntable_axis: [0, -1, -0.4]\n"
      // White, black and one column bit: the step uses the white frame only.
      "patterns:\n  family: gray\n  params: {rows: \"false\", inverses: \"false\", lowest_bit: \"" +
          std::to_string(top_bit) + "\"}\n",
      "station.yaml");
  options.station_views = {5, -60, 30};
  std::vector<double> angles;
  options.turn = [&](int, int, double angle_deg) {
    angles.push_back(angle_deg);
    return true;
  };
  const TurntableStepResult result = RunTurntableStep(calibration, options, folder, folder + "/axis.yaml");
  std::printf("%s\n", result.fit.BriefReport().c_str());
  EXPECT_EQ(angles, (std::vector<double>{-60, -30, 0, 30, 60}));
  EXPECT_EQ(result.fit.used_views, 5);
  const TurntableAxis truth{Eigen::Vector3d(0, 0, 500), Eigen::Vector3d(0, -1, -0.4)};
  const double direction_error = AngleBetweenDeg(result.fit.axis.direction, truth.direction);
  const double point_error = DistanceFromAxis(result.fit.axis.point_mm, truth);
  std::printf("against the station's axis: direction %.4f deg, point %.4f mm across it\n", direction_error,
              point_error);
  EXPECT_LT(direction_error, 0.1);
  EXPECT_LT(point_error, 0.5);

  options.turn = [](int view, int, double) { return view < 2; };
  EXPECT_THAT(InputErrorText([&] { RunTurntableStep(calibration, options, folder, folder + "/axis2.yaml"); }),
              ::testing::AllOf(::testing::HasSubstr("the board was recorded at 2 of 5 turntable angles"),
                               ::testing::HasSubstr("--views 5 --first-deg -60 --step-deg 30 --resume")));
}

}  // namespace
}  // namespace stria
