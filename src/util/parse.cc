#include "util/parse.h"

#include <stdexcept>

namespace stria {
namespace {

// Calls `parse(text, &used)` and accepts the result only when it used all of `text`.
template <typename T, typename Parse>
std::optional<T> ParseWhole(const std::string& text, Parse parse) {
  size_t used = 0;
  T value{};
  try {
    value = parse(text, &used);
  } catch (const std::exception&) {
    return std::nullopt;
  }
  if (used == 0 || used != text.size()) return std::nullopt;
  return value;
}

}  // namespace

std::optional<int> ParseInt(const std::string& text) {
  return ParseWhole<int>(text, [](const std::string& t, size_t* used) { return std::stoi(t, used); });
}

std::optional<double> ParseDouble(const std::string& text) {
  return ParseWhole<double>(text, [](const std::string& t, size_t* used) { return std::stod(t, used); });
}

}  // namespace stria
