// The wizard's turntable-axis step (docs/calibration.md, *The wizard*; docs/carving.md, *Calibrating the
// turntable axis*): after the rig calibration, a chessboard fixed on the turntable is photographed at several
// angles, replayed from a recorded session (one view per angle) or rendered by the simulated rig, and the axis is
// fitted with the calibration just solved (calib/turntable_axis.h, as `stria calibrate-turntable` does). The axis
// file is written and, when asked, applied to a scan session.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "calib/board_detect.h"
#include "calib/turntable_axis.h"
#include "geometry/calibration.h"
#include "geometry/turntable.h"
#include "pipeline/record.h"
#include "sim/turntable.h"

namespace stria {

struct TurntableStepOptions {
  ChessboardSpec board;        // the board on the turntable (a chessboard)
  TurntableAxisOptions axis;   // the fit
  std::string session;         // a recorded board-on-turntable session; empty: recorded at `station`, or rendered
  // A station (session empty): the board views are recorded there (pipeline/record.h RecordTurntableScan, one view
  // per angle of station_views) into <work_folder>/turntable_board, `turn` called before each view (the operator
  // turns the table; on a sim station with sim.turntable and the board scene the simulated table turns itself).
  std::optional<StationConfig> station;
  TurntableRecordOptions station_views{9, -60, 15};
  TurnTable turn;
  // The simulated rig (session empty, no station): the default rig at this scale (it must be the one the
  // calibration poses came from), the board standing 20 mm before `sim_axis` at the angles of `views`.
  double sim_scale = 0.5;
  double sim_noise_sigma = 0.01;  // fraction of full scale
  uint64_t sim_seed = 7;
  TurntableAxis sim_axis{Eigen::Vector3d(0, 0, 500), Eigen::Vector3d(0, -1, -0.4)};
  TurntableBoardSimOptions views;

  std::string Check() const;
};

struct TurntableStepResult {
  std::string session;    // the board session used (recorded, or the one rendered)
  TurntableAxisFit fit;
  std::string axis_file;  // written
  std::string applied_to; // the scan session whose session.yaml received the axis ("" when none)
};

// Runs the step: when options.session is empty, records (options.station) or renders the board session into
// <work_folder>/turntable_board; fits the axis with `calibration`, writes `axis_path` (WriteTurntableAxisFile)
// and, when `apply` is not empty, the axis into that scan session's session.yaml (ApplyTurntableAxis). Throws
// InputError (naming the session or file) for a chessboard spec that is not a chessboard, a session without
// usable board views, or a bad `apply`; the operator stopping before every view was recorded is an InputError
// too (the views recorded stay).
TurntableStepResult RunTurntableStep(const RigCalibration& calibration, const TurntableStepOptions& options,
                                     const std::string& work_folder, const std::string& axis_path,
                                     const std::string& apply = "");

}  // namespace stria
