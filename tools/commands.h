// The stria subcommands. Each parses its flags, checks paths, calls one library function and returns the exit
// status; errors are thrown (util/error.h) and reported by main().
#pragma once

namespace stria {

int RunSimulate(int argc, char** argv);
int RunReconstruct(int argc, char** argv);
int RunPatterns(int argc, char** argv);
int RunImport(int argc, char** argv);
int RunCalibration(int argc, char** argv);
int RunCalibrate(int argc, char** argv);
// RunCalibrate parses every flag once and hands interactive use and --rig to the wizard (tools/calibrate_args.h).
int RunRecord(int argc, char** argv);
int RunDevices(int argc, char** argv);
int RunCarve(int argc, char** argv);
int RunCalibrateTurntable(int argc, char** argv);  // tools/cmd_calibrate_turntable.cc
int RunFuse(int argc, char** argv);
int RunScan(int argc, char** argv);

}  // namespace stria
