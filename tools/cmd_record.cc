#include <string>
#include <vector>

#include "commands.h"
#include "flags.h"
#include "capture/session.h"
#include "pipeline/record.h"
#include "turntable_prompt.h"
#include "util/logging.h"

namespace stria {

int RunRecord(int argc, char** argv) {
  std::string rig;
  std::string pattern;
  RecordOptions options;
  FlagParser flags("record",
                   "stria record: scan at the station: show the pattern sequence, capture each pattern in sync and\n"
                   "write the session as it goes (crash-safe; --resume adds what an interrupted run lacks).\n\n"
                   "Example:\n"
                   "  stria record --rig config/station.sim.yaml --out scans/plane   (the simulated station)\n"
                   "  stria reconstruct scans/plane --out scans/plane/reconstruction\n"
                   "  stria record --rig station.yaml --out scans/part1               (the real station)\n"
                   "  stria record --rig station.yaml --out scans/part1 --resume      (after an unplug or a crash)\n"
                   "  stria record --rig station.yaml --out scans/part1 --reconnect-timeout 60\n"
                   "      (an unplugged camera replugged within a minute: the scan goes on)\n"
                   "  stria record --rig config/station.sim.yaml --pattern colour-stripes --out scans/oneshot\n"
                   "      (one colour frame; needs a colour camera: YUYV, Bayer or MJPG)\n"
                   "  stria record --rig station.yaml --out scans/bunny --views 12\n"
                   "      (a turntable scan: before each view you turn the table by 30 degrees and press Enter;\n"
                   "       then stria calibrate-turntable --session BOARD ... --apply scans/bunny, and stria scan)\n"
                   "  stria record --rig station.yaml --out scans/bunny --view 3 --turntable-deg 90\n"
                   "      (one more view added to the session)\n\n"
                   "config/station.example.yaml documents the station file; docs/devices.md the devices and sync.");
  flags.AddString("rig", &rig, "station file (camera, projector, sync, patterns)");
  flags.AddString("out", &options.out, "session folder to write");
  flags.AddInt("view", &options.view, "view (turntable position) to record; a new view is added to the session");
  flags.AddDouble("turntable-deg", &options.turntable_deg, "the turntable's angle of --view, degrees");
  TurntableRecordOptions turntable;
  turntable.views = 0;
  flags.AddInt("views", &turntable.views,
               "record a turntable scan of this many views (0: one view, --view); the operator turns the table "
               "before each");
  flags.AddDouble("first-deg", &turntable.first_deg, "--views: the angle of view 0, degrees");
  flags.AddDouble("step-deg", &turntable.step_deg, "--views: degrees between views (default 360 / views)");
  flags.AddString("pattern", &pattern,
                  "pattern family: gray or colour-stripes (default: the station file's patterns.family)");
  flags.AddBool("resume", &options.resume, "add the missing frames to the partial session in --out");
  flags.AddBool("overwrite", &options.overwrite, "replace a session already in --out");
  flags.AddDouble("reconnect-timeout", &options.reconnect_timeout_s,
                  "seconds to wait for an unplugged camera to come back (by its path) and go on; 0 = stop, "
                  "keep the partial session for --resume");
  flags.Require("rig");
  flags.Require("out");
  if (!flags.Parse(argc, argv, 2)) return 0;
  StationConfig station = ReadStationConfig(rig);
  if (!pattern.empty() && pattern != station.patterns.family) {
    station.patterns.family = pattern;  // the station file's params belong to its own family
    station.patterns.params.clear();
  }
  if (turntable.views > 0) {
    const std::vector<RecordSummary> summaries =
        RecordTurntableScan(station, options, turntable, OperatorTurnsTable(station));
    for (const RecordSummary& summary : summaries) STRIA_LOG(Info) << summary.BriefReport();
    STRIA_LOG(Info) << summaries.size() << " views recorded into " << options.out;
    const Session session = Session::Open(options.out);
    if (static_cast<int>(session.Views().size()) < turntable.views) {
      STRIA_LOG(Info) << "the session holds " << session.Views().size() << " of " << turntable.views
                      << " views; go on with the same command and --resume";
      return 0;
    }
    if (!session.manifest().turntable.known) {
      STRIA_LOG(Info) << "next: the turntable axis (the board on the table, recorded the same way): stria "
                         "calibrate-turntable --session BOARD --calibration rig.yaml --board 9x7 --square S --out "
                         "axis.yaml --apply "
                      << options.out;
    }
    STRIA_LOG(Info) << "then: stria scan --session " << options.out << " --out " << options.out << "/scan";
    return 0;
  }
  const RecordSummary summary = RecordScan(station, options);
  STRIA_LOG(Info) << summary.BriefReport();
  STRIA_LOG(Info) << "next: stria reconstruct " << options.out << " --out " << options.out << "/reconstruction";
  return 0;
}

}  // namespace stria
