#include <cstdio>
#include <sstream>

#include "calib/calibrate_session.h"
#include "commands.h"
#include "flags.h"
#include "geometry/calibration.h"
#include "util/error.h"
#include "util/logging.h"

namespace stria {

int RunCalibrate(int argc, char** argv) {
  // Interactive use, poses from a rig (--rig) and --help go to the wizard (tools/calibrate_wizard.cc).
  if (WantsCalibrateWizard(argc, argv)) return RunCalibrateWizard(argc, argv);
  std::string session;
  std::string board_size = "9x7";
  double square_mm = 0;
  std::string out;
  std::string loss = "huber";
  bool non_interactive = false;
  bool no_cross_validation = false;
  SessionCalibrationOptions options;
  FlagParser flags("calibrate",
                   "stria calibrate: calibrate camera and projector from a session of chessboard or ChArUco poses.\n\n"
                   "Example:\n"
                   "  stria simulate --scene board --poses 20 --out scans/cal\n"
                   "  stria calibrate --session scans/cal --board 9x7 --square 20 --out rig.yaml --non-interactive\n"
                   "  stria reconstruct scans/sphere --calibration rig.yaml --out scans/sphere/reconstruction\n"
                   "A ChArUco board (poses partly out of view still count):\n"
                   "  stria simulate --scene board --board charuco:10x8:20:15:DICT_4X4_50 --poses 20 --out scans/cc\n"
                   "  stria calibrate --session scans/cc --board charuco:10x8:20:15:DICT_4X4_50 --out rig.yaml "
                   "--non-interactive\n\n"
                   "Every view of the session is one board pose with a full Gray-code sequence (columns and rows,\n"
                   "white and black). Each pose is checked (board found, projector corners decoded) and left out\n"
                   "with its reason when it fails; then camera, projector and projector_from_camera are refined\n"
                   "jointly (Ceres) and a report says how good the result is. The file is written only when the\n"
                   "solve succeeded.");
  flags.AddString("session", &session, "session folder with one board pose per view");
  flags.AddString("board", &board_size,
                  "chessboard inner corners COLSxROWS, e.g. 9x7; or a ChArUco board "
                  "charuco:SXxSY:SQUARE_MM:MARKER_MM:DICT (squares), e.g. charuco:10x8:20:15:DICT_4X4_50");
  flags.AddDouble("square", &square_mm, "square side in mm (a ChArUco --board may give it instead)");
  flags.AddString("out", &out, "calibration file to write (.yaml)");
  flags.AddBool("non-interactive", &non_interactive, "run every step without asking (scripts, tests)");
  flags.AddString("loss", &loss, "robust loss: huber, cauchy or none");
  flags.AddDouble("loss-scale", &options.calibrate.loss_scale_px, "robust loss scale, pixels");
  flags.AddBool("fix-k3", &options.calibrate.fix_k3, "keep k3 at 0");
  flags.AddBool("fix-tangential", &options.calibrate.fix_tangential, "keep p1, p2 at 0");
  flags.AddBool("fix-principal-point", &options.calibrate.fix_principal_point, "keep cx, cy at the image centre");
  flags.AddInt("min-views", &options.calibrate.min_views, "usable poses needed");
  flags.AddBool("no-cross-validation", &no_cross_validation, "skip leave-one-pose-out (faster)");
  flags.Require("session");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  if (!non_interactive) {
    ThrowInputError("stria calibrate", "the interactive wizard is not available yet",
                    "Run with --non-interactive on a recorded session");
  }
  if (loss == "huber") {
    options.calibrate.loss = RobustLoss::kHuber;
  } else if (loss == "cauchy") {
    options.calibrate.loss = RobustLoss::kCauchy;
  } else if (loss == "none") {
    options.calibrate.loss = RobustLoss::kNone;
  } else {
    ThrowInputError("stria calibrate --loss", "'" + loss + "' is not a loss Stria has", "Use huber, cauchy or none");
  }
  options.calibrate.cross_validation = !no_cross_validation;
  if (square_mm <= 0 && board_size.rfind("charuco:", 0) != 0) {
    ThrowInputError("stria calibrate --square", "no square size given",
                    "Give the board's square side in mm, e.g. --square 20");
  }
  const ChessboardSpec board = ParseBoard(board_size, square_mm, "stria calibrate --board/--square");
  LogHeading("calibrate " + session);
  const SessionCalibration calibration = CalibrateSession(session, board, options);
  for (const PoseCheck& pose : calibration.poses) {
    if (pose.usable) {
      std::printf("pose %d: ok, %d of %d projector corners (%d of %d board corners seen)\n", pose.view,
                  pose.projector_corners, board.NumCorners(), static_cast<int>(pose.detection.corners.size()),
                  board.NumCorners());
    } else {
      std::printf("pose %d: left out: %s\n", pose.view, pose.reason.c_str());
    }
  }
  const CalibrationResult& result = calibration.result;
  std::printf("%s", CalibrationReport(result).c_str());
  if (!result.ok) {
    ThrowInputError(session, "the calibration failed: " + result.failure + "; nothing was written to " + out,
                    "Check the poses listed above and capture more");
  }
  RigCalibration rig = result.calibration;
  rig.run.present = true;
  rig.run.board = board.Describe();
  for (const ViewReport& view : result.views) {
    if (!view.used) continue;
    rig.run.views.push_back(view.view);
    rig.run.view_rms_px.push_back(view.rms_px);
  }
  rig.run.camera_sigma = result.camera_sigma;
  rig.run.projector_sigma = result.projector_sigma;
  for (int i = 0; i < 3; ++i) {
    rig.run.rotation_sigma_deg[i] = result.rotation_sigma_deg(i);
    rig.run.translation_sigma_mm[i] = result.translation_sigma_mm(i);
  }
  rig.run.heldout_rms_px = result.heldout_rms_px;
  rig.run.outliers = result.outliers;
  rig.source = "stria calibrate " + session;
  WriteCalibration(out, rig);
  std::printf("calibration written to %s\n", out.c_str());
  return 0;
}

}  // namespace stria
