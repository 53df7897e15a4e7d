#include "wizard/turntable_step.h"

#include <filesystem>
#include <sstream>

#include "pattern/gray_code.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/file_util.h"
#include "util/logging.h"
#include "util/options.h"

namespace stria {

std::string TurntableStepOptions::Check() const {
  const std::string board_violation = board.Check();
  if (!board_violation.empty()) return "board: " + board_violation;
  const std::string axis_violation = axis.Check();
  if (!axis_violation.empty()) return "axis: " + axis_violation;
  if (session.empty() && station) {
    STRIA_CHECK_OPTION(static_cast<bool>(turn), "turn is empty; a station needs the operator's turn callback");
    const std::string views_violation = station_views.Check();
    if (!views_violation.empty()) return "station_views: " + views_violation;
  } else if (session.empty()) {
    STRIA_CHECK_OPTION_GT(sim_scale, 0.0);
    STRIA_CHECK_OPTION_GE(sim_noise_sigma, 0.0);
    STRIA_CHECK_OPTION(sim_axis.direction.norm() > 0, "sim_axis.direction must not be zero");
    const std::string views_violation = views.Check();
    if (!views_violation.empty()) return "views: " + views_violation;
  }
  return "";
}

TurntableStepResult RunTurntableStep(const RigCalibration& calibration, const TurntableStepOptions& options,
                                     const std::string& work_folder, const std::string& axis_path,
                                     const std::string& apply) {
  ThrowIfInvalid(options, "TurntableStepOptions");
  if (options.board.kind != BoardKind::kChessboard) {
    ThrowInputError("the turntable-axis step", "takes a chessboard on the turntable",
                    "Fix a chessboard to the turntable (ChArUco boards are not supported by this step yet)");
  }
  TurntableStepResult result;
  result.session = options.session;
  if (result.session.empty() && options.station) {
    result.session = (std::filesystem::path(work_folder) / "turntable_board").string();
    LogHeading("recording the board on the turntable of " + options.station->path);
    MakeDirectories(work_folder);
    RecordOptions record;
    record.out = result.session;
    record.overwrite = true;
    const size_t recorded =
        RecordTurntableScan(*options.station, record, options.station_views, options.turn).size();
    if (recorded < static_cast<size_t>(options.station_views.views)) {
      const TurntableRecordOptions& views = options.station_views;
      std::ostringstream remedy;
      remedy << "Record the missing angles (stria record --rig " << options.station->path << " --out "
             << result.session << " --views " << views.views << " --first-deg " << views.first_deg
             << " --step-deg " << views.step_deg << " --resume) and pass the session with --turntable-session";
      ThrowInputError(result.session,
                      "the board was recorded at " + std::to_string(recorded) + " of " +
                          std::to_string(views.views) + " turntable angles",
                      remedy.str());
    }
  } else if (result.session.empty()) {
    result.session = (std::filesystem::path(work_folder) / "turntable_board").string();
    LogHeading("rendering the board on the simulated turntable");
    SimRigOptions rig;
    rig.rig = ScaledSimCalibration(options.sim_scale);
    rig.scene.turntable_point_mm = options.sim_axis.point_mm;
    rig.scene.turntable_axis = options.sim_axis.direction;
    rig.scene.board_cols = options.board.cols;  // inner corners
    rig.scene.board_rows = options.board.rows;
    rig.scene.board_square_mm = options.board.square_mm;
    rig.photometry.noise_sigma = options.sim_noise_sigma;
    rig.seed = options.sim_seed;
    GrayCodeOptions code;
    code.projector_width = rig.rig.projector.width;
    code.projector_height = rig.rig.projector.height;
    // Only the white frame is used: white, black and the column code's top bit.
    code.rows = false;
    code.inverses = false;
    code.lowest_bit = GrayBitsFor(code.projector_width) - 1;
    MakeDirectories(work_folder);
    SimulateTurntableBoardSession(rig, options.views, ToSpec(code), result.session, /*overwrite=*/true);
  }
  result.fit = CalibrateTurntableAxis(result.session, calibration, options.board, options.axis);
  WriteTurntableAxisFile(axis_path, result.fit);
  result.axis_file = axis_path;
  if (!apply.empty()) {
    ApplyTurntableAxis(apply, result.fit.axis);
    result.applied_to = apply;
  }
  return result;
}

}  // namespace stria
