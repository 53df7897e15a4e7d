#include <cstdio>
#include <string>

#include "calib/board_detect.h"
#include "calib/turntable_axis.h"
#include "commands.h"
#include "flags.h"
#include "geometry/calibration.h"

namespace stria {

int RunCalibrateTurntable(int argc, char** argv) {
  std::string session;
  std::string calibration;
  std::string board_size = "9x7";
  double square_mm = 20;
  std::string out;
  std::string apply;
  TurntableAxisOptions options;
  FlagParser flags("calibrate-turntable",
                   "stria calibrate-turntable: the turntable's axis (direction and a point, camera frame) from a\n"
                   "chessboard fixed on the turntable, photographed at several angles with the calibrated camera.\n\n"
                   "Example:\n"
                   "  stria simulate --scene board --views 9 --step-deg 15 --turntable-axis 0,-1,-0.4 --out tt\n"
                   "  stria calibrate-turntable --session tt --calibration tt/ground_truth/calibration.yaml \\\n"
                   "      --board 9x7 --square 20 --out tt/axis.yaml\n\n"
                   "Each view of the session is one turntable angle (record it with stria record, one view per\n"
                   "angle; its white frame is searched for the board). Writes axis.yaml: the session key\n"
                   "`turntable: {...}` (paste it into a scan's session.yaml), the residuals, the leave-one-view-out\n"
                   "uncertainties and each view's fitted angle; --apply SCAN writes the axis into a scan session's\n"
                   "session.yaml. docs/carving.md explains.");
  flags.AddString("session", &session, "session of the board on the turntable, one view per angle");
  flags.AddString("calibration", &calibration, "the rig's calibration.yaml (the camera's lens is used)");
  flags.AddString("board", &board_size, "inner corners COLSxROWS");
  flags.AddDouble("square", &square_mm, "square side, mm");
  flags.AddString("out", &out, "axis.yaml to write");
  flags.AddString("apply", &apply, "also write the axis into this scan session's session.yaml");
  flags.AddInt("min-views", &options.min_views, "views with a board pose needed");
  flags.AddDouble("max-pose-rms", &options.max_view_rms_px, "leave out views whose board pose reprojects worse, px");
  flags.Require("session");
  flags.Require("calibration");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  const ChessboardSpec board = ParseBoardSize(board_size, square_mm, "stria calibrate-turntable --board");
  const RigCalibration rig = ReadCalibration(calibration);
  const TurntableAxisFit fit = CalibrateTurntableAxis(session, rig, board, options);
  WriteTurntableAxisFile(out, fit);
  std::printf("%s\nwritten to %s\n", fit.BriefReport().c_str(), out.c_str());
  if (!apply.empty()) {
    ApplyTurntableAxis(apply, fit.axis);
    std::printf("the axis is now the turntable of %s/session.yaml\n", apply.c_str());
  }
  return 0;
}

}  // namespace stria
