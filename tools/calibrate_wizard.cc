// stria calibrate: the calibration wizard's terminal front end (src/wizard/wizard.h holds the steps). Interactive
// on a terminal: one line per answer, the first letter counts ([a]ccept [r]eject [d]o again [s]olve [q]uit).
// With --non-interactive (or when stdin is not a terminal) the same steps run without questions: every usable pose
// is accepted, then it solves, reports and writes. `stria calibrate --session S --non-interactive` without --rig
// stays with cmd_calibrate.cc (CalibrateSession); everything else comes here (WantsCalibrateWizard).
#include <unistd.h>

#include <cctype>
#include <cstdint>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "calib/board_detect.h"
#include "capture/station.h"
#include "commands.h"
#include "flags.h"
#include "pipeline/record.h"
#include "sim/sim_rig.h"
#include "util/error.h"
#include "util/logging.h"
#include "wizard/pose_source.h"
#include "wizard/response.h"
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

// Measures the response (a simulated station: its rig; other stations: not available yet) and the latency of the
// station in `path`, and stores both in the file.
void MeasureResponseAndLatency(const std::string& path, double margin_ms) {
  const StationConfig station = ReadStationConfig(path);
  LogHeading("projector response and latency (" + path + ")");
  ResponseCurve curve;
  if (station.camera_kind == "sim") {
    SimRigOptions options;
    options.rig = ScaledSimCalibration(station.sim.scale);
    options.scene.name = "plane";
    options.scene.distance_mm = station.sim.distance_mm;
    options.photometry.noise_sigma = station.sim.noise;
    options.seed = station.sim.seed;
    const SimRig rig(options);
    int frame = 0;
    curve = MeasureResponse([&](const cv::Mat& image) { return rig.Render(image, frame++); },
                            options.rig.projector.width, options.rig.projector.height, ResponseOptions(), path);
    std::printf("response: gamma %.4f (fit RMS %.4f of full scale, %d pixels, %zu levels)\n", curve.gamma,
                curve.fit_rms, curve.pixels, curve.levels.size());
  } else {
    std::printf("response: not measured (the grey ramp needs the simulated station for now)\n");
  }
  const MeasureLatencySummary summary = MeasureStationLatency(station, LatencyOptions());
  const LatencyEstimate latency = EstimateLatency(summary.result.latencies_ms, margin_ms);
  std::printf("latency: median %.1f ms, p95 %.1f ms over %d trials; + margin %.1f ms -> sync.latency_ms %.0f\n",
              latency.median_ms, latency.p95_ms, latency.trials, latency.margin_ms, latency.recommended_ms);
  UpdateStationResponse(path, curve, latency);
  std::printf("stored in %s\n", path.c_str());
}

}  // namespace

bool WantsCalibrateWizard(int argc, char** argv) {
  bool non_interactive = false, rig = false, help = false;
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    non_interactive = non_interactive || arg == "--non-interactive" || arg == "--non-interactive=true";
    rig = rig || arg == "--rig" || arg.rfind("--rig=", 0) == 0;
    help = help || arg == "--help" || arg == "-h";
  }
  return help || rig || !non_interactive;
}

int RunCalibrateWizard(int argc, char** argv) {
  std::string session, rig = "sim", board_text = "9x7", out, report, record_out;
  double square_mm = 20, latency_margin_ms = 10;
  bool non_interactive = false, measure_response = false, overwrite = false, no_cross_validation = false;
  SimPoseSourceOptions sim;
  FlagParser flags("calibrate",
                   "stria calibrate: calibrate the camera and the projector from board poses, guided.\n\n"
                   "Example (the simulated rig, interactive on a terminal):\n"
                   "  stria calibrate --rig sim --board 9x7 --square 20 --out rig.yaml\n"
                   "Example (a recorded calibration session, no questions):\n"
                   "  stria calibrate --session poses --board 9x7 --square 20 --out rig.yaml --non-interactive\n"
                   "Example (the station; also measures the projector response and latency into the file):\n"
                   "  stria calibrate --rig config/station.sim.yaml --measure-response --record-out poses \\\n"
                   "      --out rig.yaml\n\n"
                   "Each pose is checked as it is captured (board found or why not, residuals, exposure, which\n"
                   "image regions and tilts are still missing); answer a (accept), r (reject), d (do again: retake\n"
                   "the same pose), s (solve) or q (quit). After solving: w (write the file and the full report),\n"
                   "c (continue capturing) or q. The full report (PNG coverage maps and residual plots, views.csv)\n"
                   "goes to --report, by default beside --out.");
  flags.AddString("session", &session, "a recorded calibration session (Gray codes with columns and rows)");
  flags.AddString("rig", &rig, "sim (the simulated rig) or a station file; ignored with --session");
  flags.AddString("board", &board_text, "inner corners, cols x rows");
  flags.AddDouble("square", &square_mm, "board square side, mm");
  flags.AddString("out", &out, "calibration file to write (.yaml)");
  flags.AddString("report", &report, "folder of the full report (default: <out without .yaml>_report)");
  flags.AddBool("non-interactive", &non_interactive, "accept every usable pose, solve and write, no questions");
  flags.AddInt("poses", &sim.max_poses, "poses the simulated rig offers; without questions, poses captured");
  int seed = 7;
  flags.AddInt("seed", &seed, "--rig sim: seed of the poses and the noise");
  flags.AddDouble("noise", &sim.noise_sigma, "--rig sim: sensor noise, fraction of full scale");
  flags.AddDouble("scale", &sim.scale, "--rig sim: image scale of the default rig (1 = 1280x1024 camera)");
  flags.AddInt("supersampling", &sim.supersampling, "--rig sim: rays per pixel per axis");
  flags.AddBool("no-cross-validation", &no_cross_validation, "skip leave-one-pose-out (faster)");
  flags.AddBool("measure-response", &measure_response,
                "station file: measure the response (gamma) and latency first and store them in it");
  flags.AddDouble("latency-margin", &latency_margin_ms, "ms added to the measured p95 latency");
  flags.AddString("record-out", &record_out, "station: session folder the poses are recorded into");
  flags.AddBool("overwrite", &overwrite, "station: replace a session already in --record-out");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  sim.seed = static_cast<uint64_t>(seed);
  if (board_text.rfind("charuco", 0) == 0) {
    ThrowInputError("stria calibrate --board", "the interactive wizard takes chessboards only so far",
                    "Calibrate a recorded ChArUco session with --session DIR --non-interactive");
  }
  sim.board = ParseBoardSize(board_text, square_mm, "stria calibrate --board");
  if (report.empty()) {
    report = out.size() > 5 && out.substr(out.size() - 5) == ".yaml" ? out.substr(0, out.size() - 5) : out;
    report += "_report";
  }
  const bool interactive = !non_interactive && isatty(STDIN_FILENO);

  std::unique_ptr<PoseSource> source;
  if (!session.empty()) {
    source = std::make_unique<SessionPoseSource>(session);
  } else if (rig == "sim") {
    source = std::make_unique<SimPoseSource>(sim);
  } else {
    if (measure_response) MeasureResponseAndLatency(rig, latency_margin_ms);
    if (record_out.empty()) {
      ThrowInputError("stria calibrate --rig " + rig, "a station needs --record-out", "Name a folder for the poses");
    }
    source = std::make_unique<StationPoseSource>(ReadStationConfig(rig), record_out, overwrite);
  }
  if (measure_response && (rig == "sim" || !session.empty())) {
    LogLine(LogLevel::kWarning, "--measure-response needs a station file (--rig station.yaml); skipped");
  }
  WizardOptions options;
  options.board = sim.board;
  options.calibration.calibrate.cross_validation = !no_cross_validation;
  CalibrationWizard wizard(options, source.get());
  Print("== Stria calibration wizard ==\nposes from: " + source->Name() + "; board " + board_text + ", " +
        std::to_string(square_mm) + " mm squares\n");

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
  return 0;
}

}  // namespace stria
