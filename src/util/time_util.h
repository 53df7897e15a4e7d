// Wall-clock time for the records files keep (sessions, calibrations).
#pragma once

#include <string>

namespace stria {

// The current UTC time as ISO 8601 to the second: "2026-12-15T03:14:07Z".
std::string UtcNowIso8601();

}  // namespace stria
