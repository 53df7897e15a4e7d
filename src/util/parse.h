// Numbers from text that operators type (flags, manifest parameters): the whole text must be the number.
#pragma once

#include <optional>
#include <string>

namespace stria {

// The integer `text` spells, or nothing when it is empty, has trailing characters or is out of range.
std::optional<int> ParseInt(const std::string& text);

// The number `text` spells, or nothing when it is empty, has trailing characters or is out of range.
std::optional<double> ParseDouble(const std::string& text);

}  // namespace stria
