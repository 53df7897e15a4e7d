// stria calibrate: the calibration wizard's terminal front end (src/wizard/wizard.h holds the steps). Interactive
// on a terminal: one line per answer, the first letter counts ([a]ccept [r]eject [d]o again [s]olve [q]uit).
// With --non-interactive (or when stdin is not a terminal) the same steps run without questions: every usable pose
// is accepted, then it solves, reports and writes. The flags are parsed once in cmd_calibrate.cc (CalibrateArgs);
// `stria calibrate --session S --non-interactive` without --rig stays there (CalibrateSession).
#include <unistd.h>

#include <cctype>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "calib/board_detect.h"
#include "calibrate_args.h"
#include "turntable_prompt.h"
#include "capture/station.h"
#include "geometry/calibration.h"
#include "pipeline/record.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/logging.h"
#include "wizard/pose_source.h"
#include "wizard/response.h"
#include "wizard/turntable_step.h"
#include "wizard/wizard.h"

namespace stria {
namespace {

// Reads one answer; returns its first non-blank character in lower case, or 'q' at the end of input.
char Ask(const std::string& prompt) {
  std::printf("%s", prompt.c_str());
  std::fflush(stdout);
  std::string line;
  if (!std::getline(std::cin, line)) {
    std::printf("\n");
    return 'q';
  }
  for (const char c : line) {
    if (c != ' ' && c != '\t' && c != '\r') return static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return '\n';
}

void Print(const std::string& text) {
  std::fputs(text.c_str(), stdout);
  std::fflush(stdout);
}

void PrintMissing(const CalibrationWizard& wizard) {
  std::string text = wizard.CoverageText();
  const std::vector<std::string> missing = wizard.Missing();
  if (missing.empty()) {
    text += "  nothing missing: solve when ready\n";
  } else {
    text += "  still missing:\n";
    for (const std::string& line : missing) text += "    - " + line + "\n";
  }
  Print(text);
}

// Measures the response (the grey ramp through the station's devices) and the latency of the station in `path`,
// and stores both in the file.
void MeasureResponseAndLatency(const std::string& path, double margin_ms) {
  const StationConfig station = ReadStationConfig(path);
  LogHeading("projector response and latency (" + path + ")");
  const ResponseCurve curve = MeasureStationResponse(station, ResponseOptions());
  std::printf("response: gamma %.4f (fit RMS %.4f of full scale, %d pixels, %zu levels)\n", curve.gamma,
              curve.fit_rms, curve.pixels, curve.levels.size());
  const MeasureLatencySummary summary = MeasureStationLatency(station, LatencyOptions());
  const LatencyEstimate latency = EstimateLatency(summary.result.latencies_ms, margin_ms);
  std::printf("latency: median %.1f ms, p95 %.1f ms over %d trials; + margin %.1f ms -> sync.latency_ms %.0f\n",
              latency.median_ms, latency.p95_ms, latency.trials, latency.margin_ms, latency.recommended_ms);
  UpdateStationResponse(path, curve, latency);
  std::printf("stored in %s\n", path.c_str());
}

// The turntable-axis step after the calibration (src/wizard/turntable_step.h): the board views replayed from
// --turntable-session, recorded at the station (--rig STATION), or rendered on the simulated turntable (--rig
// sim); the axis written and applied.
void RunTurntableAxisStep(const CalibrateArgs& args, const SimPoseSourceOptions& sim, const std::string& report,
                          const RigCalibration& calibration, bool interactive) {
  const bool at_station = args.turntable_session.empty() && !args.rig.empty() && args.rig != "sim";
  const bool simulated = args.turntable_session.empty() && !at_station;
  if (simulated && !args.session.empty()) {
    ThrowInputError("stria calibrate --turntable", "the poses came from a recorded session, so there is no "
                    "simulated turntable to render the board on",
                    "Pass the recorded board-on-turntable session with --turntable-session");
  }
  const std::string source = simulated    ? std::string("the board on the simulated turntable")
                             : at_station ? "the board on the turntable of " + args.rig
                                          : "board views from " + args.turntable_session;
  Print("-- turntable axis: " + source + " --\n");
  TurntableStepOptions options;
  options.board = sim.board;
  options.session = args.turntable_session;
  if (at_station) {
    options.station = ReadStationConfig(args.rig);
    options.station_views = args.turntable_views;
    if (!TableTurnsItself(*options.station)) {
      Print("Fix the chessboard upright on the turntable, facing the camera, in view at every angle.\n");
    }
    options.turn = OperatorTurnsTable(*options.station);
  }
  options.sim_scale = sim.scale;
  options.sim_noise_sigma = sim.noise_sigma;
  options.sim_seed = sim.seed;
  std::string axis_out = args.turntable_out;
  if (axis_out.empty()) {
    axis_out = args.out.size() > 5 && args.out.substr(args.out.size() - 5) == ".yaml"
                   ? args.out.substr(0, args.out.size() - 5)
                   : args.out;
    axis_out += "_turntable_axis.yaml";
  }
  std::string apply = args.turntable_apply;
  if (apply.empty() && interactive) {
    std::printf("scan session to write the axis into (empty: none) > ");
    std::fflush(stdout);
    std::getline(std::cin, apply);
    while (!apply.empty() && (apply.back() == ' ' || apply.back() == '\r')) apply.pop_back();
  }
  const TurntableStepResult result = RunTurntableStep(calibration, options, report, axis_out, apply);
  Print(result.fit.BriefReport() + "\naxis written to " + result.axis_file + "\n");
  if (!result.applied_to.empty()) Print("the axis is now the turntable of " + result.applied_to + "/session.yaml\n");
}

}  // namespace

int RunCalibrateWizard(const CalibrateArgs& args) {
  const std::string& session = args.session;
  const std::string rig = args.rig.empty() ? "sim" : args.rig;
  const std::string& board_text = args.board;
  const std::string& out = args.out;
  const double square_mm = args.square_mm;
  SimPoseSourceOptions sim = args.sim;
  sim.board = ParseBoard(board_text, square_mm, "stria calibrate --board/--square");
  std::string report = args.report;
  if (report.empty()) {
    report = out.size() > 5 && out.substr(out.size() - 5) == ".yaml" ? out.substr(0, out.size() - 5) : out;
    report += "_report";
  }
  const bool interactive = !args.non_interactive && isatty(STDIN_FILENO);

  std::unique_ptr<PoseSource> source;
  if (!session.empty()) {
    source = std::make_unique<SessionPoseSource>(session);
  } else if (rig == "sim") {
    source = std::make_unique<SimPoseSource>(sim);
  } else {
    if (args.measure_response) MeasureResponseAndLatency(rig, args.latency_margin_ms);
    if (args.record_out.empty()) {
      ThrowInputError("stria calibrate --rig " + rig, "a station needs --record-out", "Name a folder for the poses");
    }
    source = std::make_unique<StationPoseSource>(ReadStationConfig(rig), args.record_out, args.overwrite);
  }
  if (args.measure_response && (rig == "sim" || !session.empty())) {
    LogLine(LogLevel::kWarning, "--measure-response needs a station file (--rig station.yaml); skipped");
  }
  WizardOptions options;
  options.board = sim.board;
  options.calibration = args.options;
  CalibrationWizard wizard(options, source.get());
  Print("== Stria calibration wizard ==\nposes from: " + source->Name() + "; board " + sim.board.Describe() + "\n");

  PoseFeedback feedback;
  int captures = 0;
  bool more = wizard.Capture(&feedback);
  if (more) {
    Print("-- step 1: exposure check (white and black frames of the first pose) --\n");
    Print(feedback.exposure.ok ? "exposure ok\n" : "exposure NEEDS WORK: " + feedback.exposure.advice + "\n");
  }
  while (true) {
    if (!interactive) {
      if (more) {
        Print(feedback.Text());
        if (!wizard.Accept()) wizard.Reject();
        // A station offers poses without end: without questions, --poses captures are taken.
        more = ++captures < sim.max_poses && wizard.Capture(&feedback);
        continue;
      }
      PrintMissing(wizard);
      break;
    }
    if (more) {
      Print(feedback.Text());
      PrintMissing(wizard);
    } else {
      Print("no more poses from " + source->Name() + "\n");
    }
    const char key = Ask(more ? "[a]ccept [r]eject [d]o again [s]olve [q]uit > " : "[s]olve [q]uit > ");
    if (key == 'q') {
      Print("quit: nothing written\n");
      return 1;
    }
    if (key == 'a' && more) {
      if (!wizard.Accept()) {
        Print("this pose is not usable (" + feedback.check.reason + "): reject it or do it again\n");
        continue;
      }
      Print("accepted (" + std::to_string(wizard.Accepted()) + " poses)\n");
      more = wizard.Capture(&feedback);
    } else if (key == 'r' && more) {
      wizard.Reject();
      Print("rejected\n");
      more = wizard.Capture(&feedback);
    } else if (key == 'd' && more) {
      if (!wizard.Redo(&feedback)) Print("this source cannot retake a pose (a recorded session)\n");
    } else if (key == 's') {
      if (wizard.Accepted() < options.calibration.calibrate.min_views) {
        Print("need at least " + std::to_string(options.calibration.calibrate.min_views) + " accepted poses (" +
              std::to_string(wizard.Accepted()) + " so far)\n");
        continue;
      }
      Print("-- solving with " + std::to_string(wizard.Accepted()) + " poses --\n");
      wizard.Solve();
      Print(wizard.BriefReport());
      const char next = Ask(wizard.result().ok ? "[w]rite [c]ontinue capturing [q]uit > " : "[c]ontinue [q]uit > ");
      if (next == 'w' && wizard.result().ok) break;
      if (next == 'q') {
        Print("quit: nothing written\n");
        return 1;
      }
    } else {
      Print("answer a, r, d, s or q\n");
    }
  }
  if (!wizard.Solved()) {
    wizard.Solve();
    Print(wizard.BriefReport());
  }
  wizard.WriteFullReport(report);
  wizard.WriteCalibrationFile(out);
  Print("full report: " + report + "\ncalibration written to " + out + "\n");
  if (args.turntable || !args.turntable_session.empty()) {
    const char key = interactive ? Ask("[t]urntable axis step [f]inish > ") : 't';
    if (key == 't') RunTurntableAxisStep(args, sim, report, ReadCalibration(out), interactive);
  }
  return 0;
}

}  // namespace stria
