// Test support for the end-to-end tests (not part of any library): the built `stria` binary run as an operator
// runs it, its exit status and everything it printed.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace stria {

// The stria binary of this build: $STRIA_BINARY_DIR/tools/stria (CTest sets the variable; ./tools/stria without).
inline std::string StriaBinary() {
  const char* dir = std::getenv("STRIA_BINARY_DIR");
  return std::string(dir != nullptr ? dir : ".") + "/tools/stria";
}

struct StriaRun {
  int status = -1;     // the exit status; -1 when the process could not start or did not exit normally
  std::string output;  // stdout and stderr, interleaved as printed
};

// Runs `stria <arguments>` through the shell (arguments are not quoted: the tests pass plain paths and flags).
inline StriaRun RunStria(const std::string& arguments) {
  const std::string command = StriaBinary() + " " + arguments + " 2>&1";
  StriaRun run;
  FILE* pipe = popen(command.c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  size_t n = 0;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) run.output.append(buffer, n);
  const int status = pclose(pipe);
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

// How often `what` occurs in `text` (overlapping occurrences counted).
inline size_t CountOccurrences(const std::string& text, const std::string& what) {
  size_t count = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++count;
  return count;
}

}  // namespace stria
