// The flags of `stria calibrate`, parsed once (tools/cmd_calibrate.cc) for both of its paths: a recorded session
// calibrated without questions (--session DIR --non-interactive, no --rig) and the wizard (tools/calibrate_wizard.cc:
// interactive on a terminal, or poses from --rig).
#pragma once

#include <string>

#include "calib/calibrate_session.h"
#include "pipeline/record.h"
#include "wizard/pose_source.h"

namespace stria {

struct CalibrateArgs {
  std::string session;     // a recorded calibration session
  std::string rig;         // empty: none given (the wizard then uses the simulated rig)
  std::string board = "9x7";
  double square_mm = 0;    // 0: not given (required except with a ChArUco --board that names it, or --rig sim)
  std::string out, report, record_out;
  double latency_margin_ms = 10;
  bool non_interactive = false, measure_response = false, overwrite = false;
  SessionCalibrationOptions options;  // loss, fixed parameters, minimum views, cross-validation, dense samples
  SimPoseSourceOptions sim;           // --rig sim (its board is filled from --board / --square)
  // The turntable-axis step after the calibration (src/wizard/turntable_step.h): offered with --turntable (--rig
  // sim renders the board on the simulated turntable; a station records it, the operator turning the table) or
  // --turntable-session (a recorded board-on-turntable session to replay); the axis goes to turntable_out (default <out without .yaml>_turntable_axis.yaml) and,
  // with --turntable-apply, into that scan session's session.yaml.
  bool turntable = false;
  std::string turntable_session, turntable_out, turntable_apply;
  TurntableRecordOptions turntable_views{9, -60, 15};  // a station: the board's angles (pipeline/record.h)
};

// The wizard's terminal front end (tools/calibrate_wizard.cc).
int RunCalibrateWizard(const CalibrateArgs& args);

}  // namespace stria
