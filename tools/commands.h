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
// The calibration wizard (tools/calibrate_wizard.cc): RunCalibrate hands over to it when WantsCalibrateWizard
// (interactive use, --rig, or --help).
int RunCalibrateWizard(int argc, char** argv);
bool WantsCalibrateWizard(int argc, char** argv);
int RunRecord(int argc, char** argv);
int RunDevices(int argc, char** argv);
int RunCarve(int argc, char** argv);
int RunCalibrateTurntable(int argc, char** argv);  // tools/cmd_calibrate_turntable.cc
int RunFuse(int argc, char** argv);
int RunScan(int argc, char** argv);

}  // namespace stria
