// The wizard's steps without a terminal: exposure advice, per-pose feedback and coverage, accept / reject / redo,
// solve against the simulated rig's true calibration, the reports and the file.
#include "wizard/wizard.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/calib_test_boards.h"
#include "capture/session.h"
#include "util/file_util.h"
#include "util/test_util.h"

namespace stria {
namespace {

TEST(Exposure, GoodClippedAndDim) {
  cv::Mat black(100, 100, CV_8UC1, cv::Scalar(20)), white(100, 100, CV_8UC1, cv::Scalar(20));
  white(cv::Rect(20, 20, 60, 60)).setTo(200);
  const ExposureCheck good = CheckExposure(white, black);
  EXPECT_TRUE(good.ok) << good.advice;
  EXPECT_NEAR(good.contrast, 180.0 / 255, 1e-6);
  EXPECT_NEAR(good.lit_fraction, 0.36, 1e-6);

  white(cv::Rect(20, 20, 60, 30)).setTo(255);
  const ExposureCheck clipped = CheckExposure(white, black);
  EXPECT_FALSE(clipped.ok);
  EXPECT_NEAR(clipped.clipped_fraction, 0.5, 1e-6);
  EXPECT_NE(clipped.advice.find("50.0 % of the lit pixels are clipped"), std::string::npos) << clipped.advice;
  EXPECT_NE(clipped.advice.find("lower the camera's exposure"), std::string::npos) << clipped.advice;

  white(cv::Rect(20, 20, 60, 60)).setTo(45);
  const ExposureCheck dim = CheckExposure(white, black);
  EXPECT_FALSE(dim.ok);
  EXPECT_NE(dim.advice.find("contrast only 9.8 %"), std::string::npos) << dim.advice;
  EXPECT_NE(dim.advice.find("raise the exposure"), std::string::npos) << dim.advice;

  const ExposureCheck dark = CheckExposure(black, black);
  EXPECT_FALSE(dark.ok);
  EXPECT_NE(dark.advice.find("does not reach the camera"), std::string::npos) << dark.advice;
}

TEST(Coverage, TextAndMissingRegions) {
  CoverageGrid grid;
  grid.cols = 6;
  grid.rows = 3;
  grid.width = 60;
  grid.height = 30;
  grid.count = {1, 2, 0, 0, 0, 0,  //
                0, 12, 0, 0, 0, 0,  //
                0, 0, 0, 0, 0, 3};
  EXPECT_EQ(grid.CoveredCells(), 4);
  EXPECT_EQ(grid.Text(), "12....\n.#....\n.....3\n");
  const std::vector<std::string> missing = grid.MissingRegions();
  // A region (2 x 1 cells here) is missing when fewer than half of its cells are covered.
  EXPECT_EQ(std::count(missing.begin(), missing.end(), "top left"), 0);
  EXPECT_EQ(std::count(missing.begin(), missing.end(), "top right"), 1);
  EXPECT_EQ(std::count(missing.begin(), missing.end(), "bottom right"), 0);
  EXPECT_EQ(missing.size(), 6u);
}

// residuals.csv against the solution: one camera row per observation of a used view (rejected ones included),
// each observed position plus its residual the corner projected with the calibration and its board pose, and
// the rows' RMS at least the inliers' camera RMS.
void ExpectResidualTableMatchesTheSolution(const std::string& path, const CalibrationResult& result,
                                           const ChessboardSpec& board_spec) {
  const std::string text = ReadFile(path);
  std::istringstream lines(text);
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "view,corner,device,observed_x_px,observed_y_px,residual_x_px,residual_y_px");
  const std::vector<Eigen::Vector3d> board = board_spec.Corners();
  const RigCalibration& c = result.calibration;
  int camera_rows = 0, projector_rows = 0;
  double sum = 0;
  while (std::getline(lines, line)) {
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream fields(line);
    int view = -1;
    size_t corner = 0;
    std::string device;
    Eigen::Vector2d observed, residual;
    ASSERT_TRUE(fields >> view >> corner >> device >> observed.x() >> observed.y() >> residual.x() >> residual.y())
        << line;
    // `view` is the id views.csv gives (ViewReport::view); the pose is that of its entry in result.views.
    const auto entry = std::find_if(result.views.begin(), result.views.end(),
                                    [&](const ViewReport& report) { return report.view == view; });
    ASSERT_NE(entry, result.views.end()) << line;
    const size_t index = static_cast<size_t>(entry - result.views.begin());
    ASSERT_LT(index, result.camera_from_board.size());
    ASSERT_LT(corner, board.size());
    const Eigen::Vector3d in_camera = result.camera_from_board[index] * board[corner];
    Eigen::Vector2d projected;
    if (device == "camera") {
      ASSERT_TRUE(c.camera.Project(in_camera, &projected));
      ++camera_rows;
      sum += residual.squaredNorm();
    } else {
      ASSERT_EQ(device, "projector");
      ASSERT_TRUE(c.projector.Project(c.projector_from_camera * in_camera, &projected));
      ++projector_rows;
    }
    EXPECT_LT((observed + residual - projected).norm(), 1e-5) << line;
  }
  int camera_observations = 0;
  for (const ViewReport& view : result.views) {
    if (view.used) camera_observations += view.camera_points + view.camera_outliers;
  }
  EXPECT_EQ(camera_rows, camera_observations);
  EXPECT_GT(projector_rows, 0);
  EXPECT_GE(std::sqrt(sum / std::max(1, camera_rows)), 0.999 * c.rms_camera_px);
}

WizardOptions Options() {
  WizardOptions options;
  options.board.cols = 9;
  options.board.rows = 7;
  options.board.square_mm = 20;
  options.calibration.calibrate.cross_validation = false;  // keeps the test short; the solver's tests cover it
  return options;
}

SimPoseSourceOptions SourceOptions(int poses) {
  SimPoseSourceOptions options;
  options.scale = 0.5;
  options.max_poses = poses;
  options.seed = 21;
  options.supersampling = kSanitizedBuild ? 1 : 2;  // 4x fewer rays under the sanitizers; the asserts hold
  return options;
}

// An operator session on the simulated rig: accepts, one rejected, one retaken, then solves. The calibration is
// checked against the rig's truth: focal lengths within 0.3 %, principal points within 5 px, projector_from_camera
// within 0.2 deg and 1 mm (8 poses of a 640x512 camera with 1 % sensor noise through the full decode path), and
// every intrinsic within 3 reported sigmas.
TEST(Wizard, OperatorSessionOnTheSimulatedRig) {
  SimPoseSource source(SourceOptions(9));
  CalibrationWizard wizard(Options(), &source);
  PoseFeedback feedback;
  EXPECT_THROW(wizard.Accept(), InternalError);
  const std::string too_few = InputErrorText([&] { wizard.Solve(); });
  EXPECT_NE(too_few.find("simulated rig: only 0 poses accepted, a calibration needs at least 3"), std::string::npos)
      << too_few;
  int captured = 0;
  while (wizard.Capture(&feedback)) {
    ++captured;
    EXPECT_TRUE(feedback.exposure.ok) << feedback.Text();
    ASSERT_TRUE(feedback.check.usable) << feedback.Text();
    EXPECT_GT(feedback.camera_homography_rms_px, 0);
    EXPECT_LT(feedback.camera_homography_rms_px, 3.0);
    EXPECT_NE(feedback.Text().find("board found, 63 of 63 corners"), std::string::npos) << feedback.Text();
    if (captured == 3) {
      wizard.Reject();
      continue;
    }
    if (captured == 5) {
      const std::vector<Eigen::Vector2d> first = feedback.check.observation.camera;
      ASSERT_TRUE(wizard.Redo(&feedback));
      EXPECT_EQ(feedback.view, 4);
      double moved = 0;  // the same pose, a new noise draw: corners agree to a fraction of a pixel
      for (size_t k = 0; k < first.size(); ++k) {
        moved = std::max(moved, (first[k] - feedback.check.observation.camera[k]).norm());
      }
      EXPECT_GT(moved, 0);
      EXPECT_LT(moved, 0.3);
    }
    ASSERT_TRUE(wizard.Accept());
  }
  EXPECT_EQ(captured, 9);
  EXPECT_EQ(wizard.Accepted(), 8);
  EXPECT_EQ(wizard.Rejected(), 1);
  EXPECT_GT(wizard.camera_coverage().CoveredCells(), 10);
  EXPECT_GT(wizard.projector_coverage().CoveredCells(), 10);
  EXPECT_NE(wizard.CoverageText().find("camera "), std::string::npos);

  const CalibrationResult& result = wizard.Solve();
  ASSERT_TRUE(result.ok) << result.failure;
  const RigCalibration& truth = source.true_calibration();
  const RigCalibration& c = result.calibration;
  const std::array<double, 9> cam = c.camera.Params(), cam_true = truth.camera.Params();
  const std::array<double, 9> proj = c.projector.Params(), proj_true = truth.projector.Params();
  for (int i = 0; i < 4; ++i) {
    const double tolerance = i < 2 ? 0.003 * cam_true[i] : 5.0;
    EXPECT_NEAR(cam[i], cam_true[i], tolerance) << "camera param " << i;
    EXPECT_NEAR(cam[i], cam_true[i], 3 * result.camera_sigma[i]) << "camera param " << i;
    const double projector_tolerance = i < 2 ? 0.003 * proj_true[i] : 5.0;
    EXPECT_NEAR(proj[i], proj_true[i], projector_tolerance) << "projector param " << i;
    EXPECT_NEAR(proj[i], proj_true[i], 3 * result.projector_sigma[i]) << "projector param " << i;
  }
  const Eigen::Matrix3d dr = c.projector_from_camera.rotation * truth.projector_from_camera.rotation.transpose();
  const double angle_deg = std::acos(std::min(1.0, 0.5 * (dr.trace() - 1))) * 180 / M_PI;
  EXPECT_LT(angle_deg, 0.2);
  EXPECT_LT((c.projector_from_camera.translation - truth.projector_from_camera.translation).norm(), 1.0);
  std::printf("wizard sim: fx err %.3f px (sigma %.3f), cx err %.3f px, proj fx err %.3f px (sigma %.3f), "
              "rotation %.4f deg, translation %.3f mm, stereo RMS %.3f px\n",
              cam[0] - cam_true[0], result.camera_sigma[0], cam[2] - cam_true[2], proj[0] - proj_true[0],
              result.projector_sigma[0], angle_deg,
              (c.projector_from_camera.translation - truth.projector_from_camera.translation).norm(),
              c.rms_stereo_px);

  const std::string brief = wizard.BriefReport();
  EXPECT_NE(brief.find("RMS camera"), std::string::npos) << brief;
  EXPECT_NE(brief.find("verdict"), std::string::npos) << brief;
  const std::string folder = MakeTestFolder();
  wizard.WriteFullReport(folder + "/report");
  for (const char* name : {"report.txt", "views.csv", "residuals.csv", "camera_coverage.png",
                           "projector_coverage.png", "camera_residuals.png", "projector_residuals.png"}) {
    EXPECT_TRUE(std::filesystem::exists(folder + "/report/" + name)) << name;
  }
  ExpectResidualTableMatchesTheSolution(folder + "/report/residuals.csv", wizard.result(), Options().board);
  wizard.WriteCalibrationFile(folder + "/rig.yaml");
  const RigCalibration read = ReadCalibration(folder + "/rig.yaml");
  EXPECT_NEAR(read.camera.fx, c.camera.fx, 1e-6 * c.camera.fx);
  EXPECT_TRUE(read.run.present);
  EXPECT_EQ(read.run.views.size(), 8u);
}

// The station source records each capture as a session of its own through the real recording path (a simulated
// station with the board scene), and the wizard checks it like any pose.
TEST(Wizard, StationSourceRecordsEachCapture) {
  const std::string folder = MakeTestFolder();
  const StationConfig station = ParseStationConfig(
      "camera:\n  kind: sim\n  device: /dev/video0\n  exposure_us: 10000\nprojector:\n  kind: sim\n"
      "sync:\n  policy: software\n  latency_ms: 70\nsim:\n  scene: board\n  scale: 0.5\n  latency_ms: 60\n",
      "test station");
  StationPoseSource source(station, folder + "/poses", false);
  CalibrationWizard wizard(Options(), &source);
  PoseFeedback feedback;
  ASSERT_TRUE(wizard.Capture(&feedback));
  EXPECT_EQ(feedback.check.detection.status, BoardStatus::kFound) << feedback.Text();
  EXPECT_TRUE(feedback.exposure.ok) << feedback.Text();
  ASSERT_TRUE(wizard.Redo(&feedback));
  EXPECT_EQ(feedback.view, 0);
  EXPECT_NE(feedback.label.find("poses/capture_001"), std::string::npos) << feedback.label;
  EXPECT_EQ(Session::Open(folder + "/poses/capture_000").Views(), (std::vector<int>{0}));
  EXPECT_EQ(Session::Open(folder + "/poses/capture_001").Views(), (std::vector<int>{0}));
  const std::string message = InputErrorText([&] { StationPoseSource again(station, folder + "/poses", false); });
  EXPECT_NE(message.find("/poses: holds calibration captures already"), std::string::npos) << message;
}

// A ChArUco board, one pose whole and one partly out of the camera's view: the wizard finds both, measures each
// pose's tilt from the corners it saw (by their ids) and adds the seen part to the coverage. The tilt measures
// against the same measure on the exact corners of the whole board (those of a partial view's unseen corners
// included): within 0.02 (their scale: 0.06 counts as a tilt).
// `stria calibrate --rig sim --partial-poses N`: the simulated rig's last N poses leave part of the board out of
// the camera's image, the others show all of it.
TEST(Wizard, SimulatedSourceOffersPartialPoses) {
  SimPoseSourceOptions options;
  options.board = ParseBoard("charuco:10x8:20:15:DICT_4X4_50", 0, "test");
  options.max_poses = 4;
  options.partial_poses = 2;
  const SimPoseSource source(options);
  ASSERT_EQ(source.truth().poses.size(), 4u);
  for (int pose = 0; pose < 4; ++pose) {
    int outside = 0;
    for (const Eigen::Vector2d& c : source.truth().poses[static_cast<size_t>(pose)].camera_corners) {
      outside += c.x() < 0 || c.y() < 0 || c.x() > source.CameraWidth() || c.y() > source.CameraHeight() ? 1 : 0;
    }
    if (pose < 2) {
      EXPECT_EQ(outside, 0) << "pose " << pose;
    } else {
      EXPECT_GT(outside, 0) << "pose " << pose;
    }
  }
  options.partial_poses = 5;
  EXPECT_NE(options.Check().find("partial_poses = 5; must be in [0, max_poses]"), std::string::npos);
}

TEST(Wizard, CharucoPosesWholeAndPartialGiveTiltAndCoverage) {
  const RenderedBoards poses = MakeRenderedBoards(2, 5, 0.5, ParseBoard("charuco:10x8:20:15:DICT_4X4_50", 0, "test"), 1,
                                                  kSanitizedBuild ? 1 : 2);
  class RenderedSource final : public PoseSource {
   public:
    explicit RenderedSource(const RenderedBoards& boards) : boards_(boards) {}
    std::string Name() const override { return "rendered poses"; }
    GrayCodeOptions Code() const override { return boards_.code; }
    int CameraWidth() const override { return boards_.rig_options.rig.camera.width; }
    int CameraHeight() const override { return boards_.rig_options.rig.camera.height; }
    bool Next(CapturedPose* pose) override {
      if (next_ >= static_cast<int>(boards_.truth.poses.size())) return false;
      pose->view = next_;
      pose->label = "pose " + std::to_string(next_);
      pose->frames = RenderBoardPose(boards_, boards_.rig_options, next_++);
      return true;
    }
    bool Retake(CapturedPose*) override { return false; }

   private:
    const RenderedBoards& boards_;
    int next_ = 0;
  } source(poses);
  WizardOptions options;
  options.board = poses.board;
  options.calibration.calibrate.cross_validation = false;
  CalibrationWizard wizard(options, &source);
  const int cols = poses.board.cols, rows = poses.board.rows;
  for (int view = 0; view < 2; ++view) {
    PoseFeedback feedback;
    ASSERT_TRUE(wizard.Capture(&feedback));
    ASSERT_TRUE(feedback.check.usable) << "pose " << view << ": " << feedback.check.reason;
    const int seen = static_cast<int>(feedback.check.detection.corners.size());
    if (view == 1) {
      EXPECT_LT(seen, poses.board.NumCorners());  // the partial pose, which the operator is told is one
      EXPECT_NE(feedback.Text().find("of the board's 63 in view: a partial view"), std::string::npos)
          << feedback.Text();
    }
    const std::vector<Eigen::Vector2d>& c = poses.truth.poses[static_cast<size_t>(view)].camera_corners;
    const Eigen::Vector2d tl = c[0], tr = c[static_cast<size_t>(cols - 1)];
    const Eigen::Vector2d br = c[static_cast<size_t>(rows * cols - 1)], bl = c[static_cast<size_t>((rows - 1) * cols)];
    const double left = (tl - bl).norm(), right = (tr - br).norm(), top = (tl - tr).norm(), bottom = (bl - br).norm();
    const double true_lr = (left - right) / (0.5 * (left + right)), true_ud = (top - bottom) / (0.5 * (top + bottom));
    std::printf("pose %d: %d of %d corners seen, tilt measures %.4f %.4f (exact corners %.4f %.4f), homography RMS "
                "%.3f px\n",
                view, seen, poses.board.NumCorners(), feedback.turn_lr, feedback.turn_ud, true_lr, true_ud,
                feedback.camera_homography_rms_px);
    EXPECT_NEAR(feedback.turn_lr, true_lr, 0.02) << "pose " << view;
    EXPECT_NEAR(feedback.turn_ud, true_ud, 0.02) << "pose " << view;
    EXPECT_GT(feedback.camera_homography_rms_px, 0);
    EXPECT_LT(feedback.camera_homography_rms_px, 2.0);
    EXPECT_NE(feedback.Text().find("  tilt:"), std::string::npos) << feedback.Text();
    ASSERT_TRUE(wizard.Accept());
  }
  EXPECT_EQ(wizard.Accepted(), 2);
  EXPECT_NE(wizard.CoverageText().find("coverage (poses per cell"), std::string::npos) << wizard.CoverageText();
}

TEST(Wizard, UnusablePoseCannotBeAcceptedAndSessionSourceErrors) {
  const std::string message = InputErrorText([] { SessionPoseSource source("/nonexistent/calibration"); });
  EXPECT_NE(message.find("/nonexistent/calibration"), std::string::npos) << message;

  // A board too large for the image at the chosen size is not found: the pose stays pending with its reason.
  class BlankSource final : public PoseSource {
   public:
    std::string Name() const override { return "blank source"; }
    GrayCodeOptions Code() const override {
      GrayCodeOptions code;
      code.projector_width = 64;
      code.projector_height = 48;
      return code;
    }
    int CameraWidth() const override { return 80; }
    int CameraHeight() const override { return 60; }
    bool Next(CapturedPose* pose) override {
      pose->label = "blank";
      pose->frames.clear();
      for (size_t i = 0; i < GrayCodeFrames(Code()).size(); ++i) {
        pose->frames.emplace_back(60, 80, CV_8UC1, cv::Scalar(i == 0 ? 200 : 20));
      }
      return true;
    }
    bool Retake(CapturedPose*) override { return false; }
  } source;
  CalibrationWizard wizard(Options(), &source);
  PoseFeedback feedback;
  ASSERT_TRUE(wizard.Capture(&feedback));
  EXPECT_FALSE(feedback.check.usable);
  EXPECT_NE(feedback.Text().find("board NOT usable"), std::string::npos) << feedback.Text();
  EXPECT_FALSE(wizard.Accept());
  EXPECT_TRUE(wizard.HasPending());
  EXPECT_FALSE(wizard.Redo(&feedback));
  wizard.Reject();
  EXPECT_FALSE(wizard.HasPending());
  EXPECT_EQ(wizard.Accepted(), 0);
}

}  // namespace
}  // namespace stria
