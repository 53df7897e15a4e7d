// The command line's side of a turntable scan at the station (`stria record --views`, `stria scan --rig`): the
// operator turns the table by hand to each view's angle and presses Enter; a simulated station's table turns
// itself.
#pragma once

#include <cstdio>
#include <iostream>
#include <string>

#include "capture/station.h"
#include "pipeline/record.h"

namespace stria {

// Whether the station's turntable turns by itself: a `kind: sim` station with sim.turntable. Otherwise the
// operator turns it.
inline bool TableTurnsItself(const StationConfig& station) {
  return station.camera_kind == "sim" && station.sim.turntable;
}

// Asks "turn the turntable to A deg (view k of N) and press Enter (q: stop)" on stdout and waits for a line on
// stdin; `q` or the end of input stops the scan. Asks nothing where TableTurnsItself(station).
inline TurnTable OperatorTurnsTable(const StationConfig& station) {
  const bool turns_itself = TableTurnsItself(station);
  return [turns_itself](int view, int views, double angle_deg) {
    if (turns_itself) return true;
    std::printf("turn the turntable to %.1f deg (view %d of %d) and press Enter (q: stop) > ", angle_deg, view + 1,
                views);
    std::fflush(stdout);
    std::string line;
    if (!std::getline(std::cin, line)) return false;
    return line.find_first_of("qQ") == std::string::npos;
  };
}

}  // namespace stria
