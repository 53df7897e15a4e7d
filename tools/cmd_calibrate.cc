// stria calibrate: one flag parser for both paths. A recorded session with --non-interactive (and no --rig) is
// calibrated here (CalibrateSession); interactive use and poses from a rig go to the wizard
// (tools/calibrate_wizard.cc) with the same parsed flags.
#include <cstdint>
#include <cstdio>
#include <sstream>

#include "calib/calibrate_session.h"
#include "calibrate_args.h"
#include "commands.h"
#include "flags.h"
#include "geometry/calibration.h"
#include "util/error.h"
#include "util/logging.h"

namespace stria {
namespace {

int CalibrateRecordedSession(const CalibrateArgs& args, const ChessboardSpec& board) {
  LogHeading("calibrate " + args.session);
  const SessionCalibration calibration = CalibrateSession(args.session, board, args.options);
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
    ThrowInputError(args.session, "the calibration failed: " + result.failure + "; nothing was written to " + args.out,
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
  rig.source = "stria calibrate " + args.session;
  WriteCalibration(args.out, rig);
  std::printf("calibration written to %s\n", args.out.c_str());
  return 0;
}

}  // namespace

int RunCalibrate(int argc, char** argv) {
  CalibrateArgs args;
  std::string loss = "huber";
  std::string corners = "saddle";
  bool no_cross_validation = false;
  int seed = 7;
  CalibrateOptions& calibrate = args.options.calibrate;
  FlagParser flags(
      "calibrate",
      "stria calibrate: calibrate camera and projector from board poses (a recorded session, the simulated rig or a\n"
      "station), guided on a terminal or without questions.\n\n"
      "Example (a recorded session, no questions):\n"
      "  stria simulate --scene board --poses 20 --out scans/cal\n"
      "  stria calibrate --session scans/cal --board 9x7 --square 20 --out rig.yaml --non-interactive\n"
      "  stria reconstruct scans/sphere --calibration rig.yaml --out scans/sphere/reconstruction\n"
      "Example (a ChArUco board: poses partly out of view still count):\n"
      "  stria simulate --scene board --board charuco:10x8:20:15:DICT_4X4_50 --poses 20 --out scans/cc\n"
      "  stria calibrate --session scans/cc --board charuco:10x8:20:15:DICT_4X4_50 --out rig.yaml "
      "--non-interactive\n"
      "Example (the wizard on the simulated rig, interactive on a terminal):\n"
      "  stria calibrate --rig sim --board 9x7 --square 20 --out rig.yaml\n"
      "Example (the wizard, then the turntable axis from a board on the simulated turntable):\n"
      "  stria calibrate --rig sim --board 9x7 --square 20 --out rig.yaml --turntable\n"
      "Example (the station; also measures the projector response and latency into the station file):\n"
      "  stria calibrate --rig config/station.sim.yaml --measure-response --record-out poses --square 20 \\\n"
      "      --out rig.yaml\n\n"
      "Every pose is a full Gray-code sequence (columns and rows, white and black). Each pose is checked (board\n"
      "found or why not, projector corners decoded, exposure, which image regions and tilts are still missing)\n"
      "and left out with its reason when it fails; then camera, projector and projector_from_camera are refined\n"
      "jointly (Ceres) and a report says how good the result is. The file is written only when the solve\n"
      "succeeded. The wizard asks after each pose: a (accept), r (reject), d (do again), s (solve) or q (quit);\n"
      "after solving: w (write the file and the full report), c (continue capturing) or q. Without a terminal\n"
      "(or with --non-interactive) every usable pose is accepted. A recorded session with --non-interactive and\n"
      "no --rig is calibrated directly (no full report).");
  flags.AddString("session", &args.session, "a recorded calibration session, one board pose per view");
  flags.AddString("rig", &args.rig,
                  "poses from: sim (the simulated rig; the default without --session) or a station file");
  flags.AddString("board", &args.board,
                  "chessboard inner corners COLSxROWS, e.g. 9x7; or a ChArUco board "
                  "charuco:SXxSY:SQUARE_MM:MARKER_MM:DICT (squares), e.g. charuco:10x8:20:15:DICT_4X4_50");
  flags.AddDouble("square", &args.square_mm,
                  "square side in mm (required, except with a ChArUco --board that names it; --rig sim: 20)");
  flags.AddString("out", &args.out, "calibration file to write (.yaml)");
  flags.AddBool("non-interactive", &args.non_interactive, "run every step without asking (scripts, tests)");
  flags.AddString("loss", &loss, "robust loss: huber, cauchy or none");
  flags.AddDouble("loss-scale", &calibrate.loss_scale_px, "robust loss scale, pixels");
  flags.AddString("corners", &corners,
                  "chessboard corner refinement: saddle (a blurred-saddle model fitted to each corner, the "
                  "default: 4x more precise than cv::cornerSubPix on rendered boards; docs/calibration.md) or "
                  "subpix (cv::cornerSubPix alone)");
  flags.AddBool("fix-k3", &calibrate.fix_k3, "keep k3 at 0 (both devices)");
  flags.AddBool("fix-tangential", &calibrate.fix_tangential, "keep p1, p2 at 0");
  flags.AddBool("fix-principal-point", &calibrate.fix_principal_point, "keep cx, cy at the image centre");
  flags.AddInt("min-views", &calibrate.min_views, "usable poses needed");
  flags.AddBool("dense", &calibrate.dense,
                "also fit the decoded board pixels (plane-constrained projector residuals; with --fix-k3 the "
                "plane check of docs/calibration.md)");
  flags.AddInt("dense-samples", &args.options.dense_samples, "--dense: decoded board pixels kept per pose");
  flags.AddBool("no-cross-validation", &no_cross_validation, "skip leave-one-pose-out (faster)");
  flags.AddString("report", &args.report, "wizard: folder of the full report (default: <out without .yaml>_report)");
  flags.AddInt("poses", &args.sim.max_poses,
               "wizard: poses the simulated rig offers; without questions, poses captured");
  flags.AddInt("seed", &seed, "--rig sim: seed of the poses and the noise");
  flags.AddInt("partial-poses", &args.sim.partial_poses,
               "--rig sim: the last this many of the --poses leave part of the board out of view (ChArUco)");
  flags.AddDouble("noise", &args.sim.noise_sigma, "--rig sim: sensor noise, fraction of full scale");
  flags.AddDouble("scale", &args.sim.scale, "--rig sim: image scale of the default rig (1 = 1280x1024 camera)");
  flags.AddInt("supersampling", &args.sim.supersampling, "--rig sim: rays per pixel per axis");
  flags.AddBool("measure-response", &args.measure_response,
                "station file: measure the response (gamma) and latency first and store them in it");
  flags.AddDouble("latency-margin", &args.latency_margin_ms, "ms added to the measured p95 latency");
  flags.AddString("record-out", &args.record_out, "station: session folder the poses are recorded into");
  flags.AddBool("overwrite", &args.overwrite, "station: replace a session already in --record-out");
  flags.AddBool("turntable", &args.turntable,
                "wizard: after the calibration, the turntable-axis step (--rig sim: the board on the simulated "
                "turntable; --rig STATION: the board recorded on the station's turntable, one view per angle, "
                "you turning the table)");
  flags.AddInt("turntable-views", &args.turntable_views.views, "wizard, a station's turntable step: board views");
  flags.AddDouble("turntable-first-deg", &args.turntable_views.first_deg,
                  "wizard, a station's turntable step: the angle of the first view, degrees");
  flags.AddDouble("turntable-step-deg", &args.turntable_views.step_deg,
                  "wizard, a station's turntable step: degrees between views");
  flags.AddString("turntable-session", &args.turntable_session,
                  "wizard: the turntable-axis step from this recorded session of a board on the turntable");
  flags.AddString("turntable-out", &args.turntable_out,
                  "wizard: axis file to write (default: <out without .yaml>_turntable_axis.yaml)");
  flags.AddString("turntable-apply", &args.turntable_apply, "wizard: also write the axis into this scan session");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  args.sim.seed = static_cast<uint64_t>(seed);
  if (loss == "huber") {
    calibrate.loss = RobustLoss::kHuber;
  } else if (loss == "cauchy") {
    calibrate.loss = RobustLoss::kCauchy;
  } else if (loss == "none") {
    calibrate.loss = RobustLoss::kNone;
  } else {
    ThrowInputError("stria calibrate --loss", "'" + loss + "' is not a loss Stria has", "Use huber, cauchy or none");
  }
  if (corners == "subpix") {
    args.options.detect.refinement = CornerRefinement::kCornerSubPix;
  } else if (corners == "saddle") {
    args.options.detect.refinement = CornerRefinement::kSaddleFit;
  } else {
    ThrowInputError("stria calibrate --corners", "'" + corners + "' is not a corner refinement Stria has",
                    "Use subpix or saddle");
  }
  calibrate.cross_validation = !no_cross_validation;
  const std::string calibrate_violation = args.options.Check();
  if (!calibrate_violation.empty()) {
    ThrowInputError("stria calibrate", "invalid option: " + calibrate_violation, "See stria calibrate --help");
  }
  const bool charuco = args.board.rfind("charuco:", 0) == 0;
  const bool sim_rig = args.session.empty() && (args.rig.empty() || args.rig == "sim");
  if (args.square_mm <= 0 && !charuco) {
    if (!sim_rig) {
      ThrowInputError("stria calibrate --square", "no square size given",
                      "Give the board's square side in mm, e.g. --square 20");
    }
    args.square_mm = 20;  // the simulated rig's board
  }
  if (!args.session.empty() && args.non_interactive && args.rig.empty()) {
    return CalibrateRecordedSession(args, ParseBoard(args.board, args.square_mm, "stria calibrate --board/--square"));
  }
  return RunCalibrateWizard(args);
}

}  // namespace stria
