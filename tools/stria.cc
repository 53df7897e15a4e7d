// stria: the one binary of the scanning station. A table of subcommands; each lives in its own file.
#include <cstdio>
#include <cstring>
#include <string>

#include "commands.h"
#include "util/error.h"
#include "util/logging.h"

namespace {

struct Command {
  const char* name;
  int (*run)(int argc, char** argv);
  const char* summary;
};

constexpr Command kCommands[] = {
    {"simulate", stria::RunSimulate, "render a scan of a known scene with the simulated rig into a session"},
    {"reconstruct", stria::RunReconstruct, "decode and triangulate a session: cloud, depth map, report"},
    {"patterns", stria::RunPatterns, "write the projector's pattern images to a folder"},
    {"import", stria::RunImport, "make a session from another tool's captured images (no copying)"},
    {"calibrate", stria::RunCalibrate, "calibrate camera and projector from a session of chessboard poses"},
    {"calibrate-turntable", stria::RunCalibrateTurntable,
     "the turntable's axis from a chessboard on the turntable at several angles: axis.yaml"},
    {"calibration", stria::RunCalibration, "calibration files: import from OpenCV stereo calibrations"},
    {"record", stria::RunRecord, "scan at the station: show the patterns, capture in sync, write the session"},
    {"carve", stria::RunCarve, "carve a multi-view session: the volume its views prove empty, carve.ply"},
    {"fuse", stria::RunFuse, "fuse a multi-view session's views into one watertight mesh (PLY, STL, OBJ)"},
    {"scan", stria::RunScan, "a multi-view session to a model: reconstruct each view, carve, fuse"},
    {"devices", stria::RunDevices, "list cameras, display outputs and USB projectors; measure the sync latency"},
};

void PrintUsage() {
  std::printf(
      "stria: a structured-light scanning station.\n\n"
      "Example, a first scan on the simulated rig:\n"
      "  stria simulate --scene plane --out scan1\n"
      "  stria reconstruct scan1 --out scan1/reconstruction\n\n"
      "Commands:\n");
  for (const Command& command : kCommands) std::printf("  %-12s %s\n", command.name, command.summary);
  std::printf("\n'stria <command> --help' shows a command's flags, with a working example.\n");
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0 ||
      std::strcmp(argv[1], "help") == 0) {
    PrintUsage();
    return argc < 2 ? 1 : 0;
  }
  if (std::strcmp(argv[1], "--version") == 0) {
    std::printf("stria %s\n", STRIA_VERSION);
    return 0;
  }
  for (const Command& command : kCommands) {
    if (std::strcmp(argv[1], command.name) != 0) continue;
    try {
      return command.run(argc, argv);
    } catch (const stria::InputError& e) {
      stria::LogLine(stria::LogLevel::kError, e.what());
      return 2;
    } catch (const stria::InternalError& e) {
      stria::LogLine(stria::LogLevel::kError, std::string("internal error (a bug in stria; please report it): ") +
                                                  e.what());
      return 3;
    } catch (const std::exception& e) {
      stria::LogLine(stria::LogLevel::kError, std::string("unexpected failure: ") + e.what());
      return 3;
    }
  }
  std::fprintf(stderr, "[stria] error: unknown command '%s'\n\n", argv[1]);
  PrintUsage();
  return 2;
}
