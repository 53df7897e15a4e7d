#include "util/error.h"

namespace stria {

std::string InputMessage(const std::string& where, const std::string& problem,
                         const std::string& what_to_do) {
  std::string message = where + ": " + problem;
  if (!what_to_do.empty()) message += ". " + what_to_do;
  return message;
}

void ThrowInputError(const std::string& where, const std::string& problem,
                     const std::string& what_to_do) {
  throw InputError(InputMessage(where, problem, what_to_do));
}

namespace internal {

CheckFailure::CheckFailure(const char* file, int line, const char* condition) {
  stream_ << file << ":" << line << ": check failed: " << condition << " ";
}

CheckFailure::~CheckFailure() noexcept(false) { throw InternalError(stream_.str()); }

}  // namespace internal
}  // namespace stria
