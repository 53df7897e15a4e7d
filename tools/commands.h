// The stria subcommands. Each parses its flags, checks paths, calls one library function and returns the exit
// status; errors are thrown (util/error.h) and reported by main().
#pragma once

namespace stria {

int RunSimulate(int argc, char** argv);
int RunReconstruct(int argc, char** argv);
int RunPatterns(int argc, char** argv);
int RunImport(int argc, char** argv);
int RunCalibration(int argc, char** argv);

}  // namespace stria
