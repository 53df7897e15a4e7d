// `stria calibrate` driven on a pseudo-terminal (forkpty) like an operator: it reads the wizard's feedback, answers
// at each prompt (accepts poses, rejects one, redoes one, solves, writes), and checks the file it wrote against
// the simulated rig's true calibration.
#include <poll.h>
#include <pty.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "calib/turntable_axis.h"
#include "geometry/calibration.h"
#include "sim/sim_rig.h"
#include "util/test_util.h"
#include "stria_runner.h"

namespace stria {
namespace {

// A child process on a pseudo-terminal: its output is collected, its prompts answered.
class Terminal {
 public:
  explicit Terminal(const std::vector<std::string>& args) {
    std::vector<char*> argv;
    for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    pid_ = forkpty(&master_, nullptr, nullptr, nullptr);
    if (pid_ == 0) {
      setenv("STRIA_LOG_LEVEL", "warning", 1);
      execv(argv[0], argv.data());
      _exit(127);
    }
  }
  ~Terminal() {
    if (master_ >= 0) close(master_);
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  bool started() const { return pid_ > 0; }

  // Reads until the output since the last answer ends with "> " (a prompt) or the child ends; returns the text
  // read. Gives up after `timeout_s`.
  std::string UntilPrompt(double timeout_s = 240) {
    const auto start = std::chrono::steady_clock::now();
    const size_t from = transcript_.size();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < timeout_s) {
      pollfd fd{master_, POLLIN, 0};
      if (poll(&fd, 1, 200) > 0) {
        char buffer[4096];
        const ssize_t n = read(master_, buffer, sizeof buffer);
        if (n <= 0) break;  // EIO: the child closed the terminal
        transcript_.append(buffer, static_cast<size_t>(n));
        if (transcript_.size() >= 2 && transcript_.compare(transcript_.size() - 2, 2, "> ") == 0) break;
      }
    }
    return transcript_.substr(from);
  }
  void Type(const std::string& line) {
    const std::string text = line + "\n";
    ASSERT_EQ(write(master_, text.data(), text.size()), static_cast<ssize_t>(text.size()));
  }
  // Reads the rest of the output until the child closes the terminal (up to 600 s: the last step of a
  // sanitizer build's wizard can run minutes without printing), then reaps it.
  int Wait() {
    UntilPrompt(600);
    int status = 0;
    waitpid(pid_, &status, 0);
    exited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  const std::string& transcript() const { return transcript_; }

 private:
  int master_ = -1;
  pid_t pid_ = -1;
  bool exited_ = false;
  std::string transcript_;
};

// 9 poses offered: 8 accepted, pose 3 rejected, pose 5 retaken before accepting it; solve, write. The file must
// read back and match the truth: focal lengths within 0.3 %, principal points within 5 px, each within 3 of the
// sigmas the file reports, projector_from_camera within 0.2 deg and 1 mm (8 poses of a 640x512 camera, 1 % sensor
// noise through the full decode path).
TEST(CalibrateWizard, OperatorOnAPseudoTerminal) {
  const std::string folder = MakeTestFolder();
  const std::string out = folder + "/rig.yaml";
  // Rendering takes most of the time; under the sanitizers one ray a pixel (the corner noise doubles, the
  // tolerances below still hold: fx error 0.4 px, cx 3.4 px of 5, measured in Release).
  Terminal terminal({StriaBinary(), "calibrate", "--rig", "sim", "--scale", "0.5", "--poses", "9", "--seed", "21",
                     "--supersampling", kSanitizedBuild ? "1" : "2", "--no-cross-validation", "--board", "9x7", "--square", "20", "--out",
                     out});
  ASSERT_TRUE(terminal.started());
  std::string screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("step 1: exposure check"), std::string::npos) << screen;
  ASSERT_NE(screen.find("exposure ok"), std::string::npos) << screen;
  for (int pose = 1; pose <= 9; ++pose) {
    ASSERT_NE(screen.find("simulated pose " + std::to_string(pose) + ": board found"), std::string::npos)
        << "pose " << pose << ":\n" << terminal.transcript();
    ASSERT_NE(screen.find("[a]ccept [r]eject [d]o again [s]olve [q]uit > "), std::string::npos) << screen;
    ASSERT_NE(screen.find("coverage (poses per cell"), std::string::npos) << screen;
    if (pose == 3) {
      terminal.Type("r");
    } else if (pose == 5) {
      terminal.Type("d");
      screen = terminal.UntilPrompt();
      ASSERT_NE(screen.find("simulated pose 5: board found"), std::string::npos) << screen;
      terminal.Type("a");
    } else {
      terminal.Type("a");
    }
    screen = terminal.UntilPrompt();
  }
  ASSERT_NE(screen.find("no more poses"), std::string::npos) << screen;
  ASSERT_NE(screen.find("[s]olve [q]uit > "), std::string::npos) << screen;
  terminal.Type("s");
  screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("solving with 8 poses"), std::string::npos) << screen;
  ASSERT_NE(screen.find("RMS camera"), std::string::npos) << screen;
  ASSERT_NE(screen.find("[w]rite [c]ontinue capturing [q]uit > "), std::string::npos) << screen;
  terminal.Type("w");
  EXPECT_EQ(terminal.Wait(), 0) << terminal.transcript();
  const std::string& all = terminal.transcript();
  EXPECT_EQ(CountOccurrences(all, "rejected\r\n"), 1u) << all;
  EXPECT_NE(all.find("accepted (8 poses)"), std::string::npos) << all;
  EXPECT_NE(all.find("calibration written to " + out), std::string::npos) << all;

  ASSERT_TRUE(std::filesystem::exists(out));
  const RigCalibration read = ReadCalibration(out);
  const RigCalibration truth = ScaledSimCalibration(0.5);
  const std::array<double, 9> cam = read.camera.Params(), cam_true = truth.camera.Params();
  const std::array<double, 9> proj = read.projector.Params(), proj_true = truth.projector.Params();
  for (int i = 0; i < 4; ++i) {
    // Focal lengths within 0.3 %, principal points within 5 px, and each within 3 of the file's own sigmas.
    EXPECT_NEAR(cam[i], cam_true[i], i < 2 ? 0.003 * cam_true[i] : 5.0) << "camera parameter " << i;
    EXPECT_NEAR(cam[i], cam_true[i], 3 * read.run.camera_sigma[i]) << "camera parameter " << i;
    EXPECT_NEAR(proj[i], proj_true[i], i < 2 ? 0.003 * proj_true[i] : 5.0) << "projector parameter " << i;
    EXPECT_NEAR(proj[i], proj_true[i], 3 * read.run.projector_sigma[i]) << "projector parameter " << i;
    std::printf("parameter %d: camera error %.3f px (sigma %.3f), projector error %.3f px (sigma %.3f)\n", i,
                cam[i] - cam_true[i], read.run.camera_sigma[i], proj[i] - proj_true[i], read.run.projector_sigma[i]);
  }
  const Eigen::Matrix3d dr = read.projector_from_camera.rotation * truth.projector_from_camera.rotation.transpose();
  EXPECT_LT(std::acos(std::min(1.0, 0.5 * (dr.trace() - 1))) * 180 / M_PI, 0.2);
  EXPECT_LT((read.projector_from_camera.translation - truth.projector_from_camera.translation).norm(), 1.0);
  EXPECT_EQ(read.run.views.size(), 8u);
  for (const char* name : {"report.txt", "views.csv", "camera_coverage.png", "projector_residuals.png"}) {
    EXPECT_TRUE(std::filesystem::exists(folder + "/rig_report/" + name)) << name;
  }
  std::printf("pty wizard: fx %.3f (true %.3f), projector fx %.3f (true %.3f), t error %.3f mm, stereo RMS %.3f px\n",
              read.camera.fx, truth.camera.fx, read.projector.fx, truth.projector.fx,
              (read.projector_from_camera.translation - truth.projector_from_camera.translation).norm(),
              read.rms_stereo_px);
}

// A ChArUco board in the wizard: each pose is found from its markers, its tilt is measured from the corners' ids,
// the coverage map fills, and the file names the board. 4 poses (3 under the sanitizers) accepted, solved,
// written; the focal lengths within 0.5 % of the truth and within 3 of the file's sigmas.
TEST(CalibrateWizard, CharucoBoardOnAPseudoTerminal) {
  const std::string folder = MakeTestFolder();
  const std::string out = folder + "/rig.yaml";
  // Under the sanitizers 3 poses (measured in Release: fx 0.27 % off, 0.9 sigma), the same asserts.
  const int poses = kSanitizedBuild ? 3 : 4;
  Terminal terminal({StriaBinary(), "calibrate", "--rig", "sim", "--scale", "0.5", "--poses", std::to_string(poses),
                     "--seed", "5",
                     "--supersampling", "2", "--no-cross-validation", "--min-views", "3", "--board",
                     "charuco:10x8:20:15:DICT_4X4_50", "--out", out});
  ASSERT_TRUE(terminal.started());
  std::string screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("board charuco 10x8 squares, 20 mm squares, 15 mm markers, DICT_4X4_50"), std::string::npos)
      << screen;
  for (int pose = 1; pose <= poses; ++pose) {
    ASSERT_NE(screen.find("simulated pose " + std::to_string(pose) + ": board found"), std::string::npos)
        << "pose " << pose << ":\n" << terminal.transcript();
    ASSERT_NE(screen.find("  tilt:"), std::string::npos) << screen;
    ASSERT_NE(screen.find("coverage (poses per cell"), std::string::npos) << screen;
    terminal.Type("a");
    screen = terminal.UntilPrompt();
  }
  ASSERT_NE(screen.find("no more poses"), std::string::npos) << screen;
  terminal.Type("s");
  screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("solving with " + std::to_string(poses) + " poses"), std::string::npos) << screen;
  terminal.Type("w");
  EXPECT_EQ(terminal.Wait(), 0) << terminal.transcript();
  EXPECT_EQ(CountOccurrences(terminal.transcript(), "accepted ("), static_cast<size_t>(poses)) << terminal.transcript();
  const RigCalibration read = ReadCalibration(out);
  EXPECT_EQ(read.run.board, "charuco 10x8 squares, 20 mm squares, 15 mm markers, DICT_4X4_50");
  const RigCalibration truth = ScaledSimCalibration(0.5);
  EXPECT_NEAR(read.camera.fx, truth.camera.fx, 0.005 * truth.camera.fx);
  EXPECT_NEAR(read.camera.fx, truth.camera.fx, 3 * read.run.camera_sigma[0]);
  EXPECT_NEAR(read.projector.fx, truth.projector.fx, 0.005 * truth.projector.fx);
  EXPECT_NEAR(read.projector.fx, truth.projector.fx, 3 * read.run.projector_sigma[0]);
  std::printf("charuco wizard: fx %.3f (true %.3f, sigma %.3f), projector fx %.3f (true %.3f, sigma %.3f)\n",
              read.camera.fx, truth.camera.fx, read.run.camera_sigma[0], read.projector.fx, truth.projector.fx,
              read.run.projector_sigma[0]);
}

// Solving too early says what is missing; quitting writes nothing.
TEST(CalibrateWizard, TooFewPosesThenQuit) {
  const std::string folder = MakeTestFolder();
  const std::string out = folder + "/rig.yaml";
  Terminal terminal({StriaBinary(), "calibrate", "--rig", "sim", "--scale", "0.5", "--poses", "3", "--supersampling",
                     "1", "--out", out});
  ASSERT_TRUE(terminal.started());
  std::string screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("simulated pose 1"), std::string::npos) << screen;
  EXPECT_NE(screen.find("at least 3 poses are needed to solve (0 accepted)"), std::string::npos) << screen;
  terminal.Type("a");
  screen = terminal.UntilPrompt();
  terminal.Type("s");
  screen = terminal.UntilPrompt();
  EXPECT_NE(screen.find("need at least 3 accepted poses (1 so far)"), std::string::npos) << screen;
  terminal.Type("q");
  EXPECT_EQ(terminal.Wait(), 1) << terminal.transcript();
  EXPECT_NE(terminal.transcript().find("quit: nothing written"), std::string::npos);
  EXPECT_FALSE(std::filesystem::exists(out));
}

// The turntable-axis step after the calibration (--turntable): the wizard solves from 4 poses, writes, then offers
// the step; the board is rendered on the simulated turntable, the axis fitted with the calibration just written,
// and applied to the session typed at the prompt (here the board session itself). Against the simulator's true
// axis (the step's default, through (0, 0, 500) along (0, -1, -0.4)), with a calibration from 4 poses only.
TEST(CalibrateWizard, TurntableAxisStepAfterTheCalibration) {
  const std::string folder = MakeTestFolder();
  const std::string out = folder + "/rig.yaml";
  Terminal terminal({StriaBinary(), "calibrate", "--rig", "sim", "--scale", "0.5", "--poses", "4", "--supersampling",
                     "1", "--no-cross-validation", "--board", "9x7", "--square", "20", "--out", out, "--turntable"});
  ASSERT_TRUE(terminal.started());
  std::string screen = terminal.UntilPrompt();
  for (int pose = 1; pose <= 4; ++pose) {
    ASSERT_NE(screen.find("simulated pose " + std::to_string(pose) + ": board found"), std::string::npos) << screen;
    terminal.Type("a");
    screen = terminal.UntilPrompt();
  }
  terminal.Type("s");
  screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("[w]rite [c]ontinue capturing [q]uit > "), std::string::npos) << screen;
  terminal.Type("w");
  screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("calibration written to " + out), std::string::npos) << screen;
  ASSERT_NE(screen.find("[t]urntable axis step [f]inish > "), std::string::npos) << screen;
  terminal.Type("t");
  screen = terminal.UntilPrompt();
  ASSERT_NE(screen.find("scan session to write the axis into (empty: none) > "), std::string::npos) << screen;
  const std::string board_session = folder + "/rig_report/turntable_board";
  terminal.Type(board_session);
  EXPECT_EQ(terminal.Wait(), 0) << terminal.transcript();
  const std::string& all = terminal.transcript();
  EXPECT_NE(all.find("-- turntable axis: the board on the simulated turntable --"), std::string::npos) << all;
  EXPECT_NE(all.find("turntable axis from 9 of 9 views"), std::string::npos) << all;
  const std::string axis_file = folder + "/rig_turntable_axis.yaml";
  EXPECT_NE(all.find("axis written to " + axis_file), std::string::npos) << all;
  EXPECT_NE(all.find("the axis is now the turntable of " + board_session + "/session.yaml"), std::string::npos)
      << all;
  const TurntableAxis fit = ReadTurntableAxisFile(axis_file);
  const TurntableAxis truth = ReadTurntableAxisFile(board_session + "/ground_truth/turntable_axis.yaml");
  const double direction_deg =
      std::acos(std::min(1.0, fit.direction.normalized().dot(truth.direction.normalized()))) * 180 / M_PI;
  const Eigen::Vector3d u = truth.direction.normalized();
  const Eigen::Vector3d off = fit.point_mm - truth.point_mm;
  const double point_mm = (off - off.dot(u) * u).norm();
  std::printf("wizard turntable step: direction %.4f deg, point %.4f mm across the axis from the truth\n",
              direction_deg, point_mm);
  // The step is `stria calibrate-turntable` with the calibration just written: the same fit, to the last digit.
  const TurntableAxisFit direct =
      CalibrateTurntableAxis(board_session, ReadCalibration(out), ChessboardSpec(), TurntableAxisOptions());
  EXPECT_LT((direct.axis.point_mm - fit.point_mm).norm(), 1e-6);
  EXPECT_LT((direct.axis.direction.normalized() - fit.direction.normalized()).norm(), 1e-9);
  // Against the truth the calibration from 4 poses dominates (its scale error moves the axis point along the
  // view; with the exact calibration the step is within 0.08 mm: wizard/turntable_step_test).
  EXPECT_LT(direction_deg, 0.5);
  EXPECT_LT(point_mm, 4.0);
  const TurntableAxis applied = ReadTurntableAxisFile(board_session + "/session.yaml");
  EXPECT_LT((applied.point_mm - fit.point_mm).norm(), 1e-6);
}

}  // namespace
}  // namespace stria
