#include "commands.h"
#include "flags.h"
#include "pipeline/record.h"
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
                   "      (one colour frame; needs a colour camera: YUYV, Bayer or MJPG)\n\n"
                   "config/station.example.yaml documents the station file; docs/devices.md the devices and sync.");
  flags.AddString("rig", &rig, "station file (camera, projector, sync, patterns)");
  flags.AddString("out", &options.out, "session folder to write");
  flags.AddInt("view", &options.view, "view (turntable position) to record");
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
  const RecordSummary summary = RecordScan(station, options);
  STRIA_LOG(Info) << summary.BriefReport();
  STRIA_LOG(Info) << "next: stria reconstruct " << options.out << " --out " << options.out << "/reconstruction";
  return 0;
}

}  // namespace stria
