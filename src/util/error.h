// Stria's one error policy.
//
// Three kinds of failure, kept apart:
//  1. A caller's bug (a null image, mismatched sizes, an index out of range): STRIA_CHECK throws
//     stria::InternalError with file:line and the failed condition. Tests catch it; the CLI reports it as a bug.
//  2. Bad input from outside the program (a file, a manifest, a device, a flag): throw stria::InputError,
//     whose message names the file or device, says what is wrong and what to do. The CLI prints the message
//     and exits with status 2; nothing already written is removed.
//  3. Outcomes that are normal for the data (a pixel that does not decode, a plane with too few points): values
//     in the result (masks, counts, status enums), never exceptions.
// Options structs report a violated constraint through Check(), built with STRIA_CHECK_OPTION_* (options.h).
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace stria {

// A programming error inside Stria or in its caller. Never expected in correct use.
class InternalError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

// Bad input from outside: the message is meant for the operator and names the file or device.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Builds "<where>: <problem>" messages; `what_to_do` is appended as ". <what_to_do>" when not empty.
std::string InputMessage(const std::string& where, const std::string& problem,
                         const std::string& what_to_do = "");

// Throws InputError(InputMessage(where, problem, what_to_do)).
[[noreturn]] void ThrowInputError(const std::string& where, const std::string& problem,
                                  const std::string& what_to_do = "");

namespace internal {

// Collects a streamed message and throws InternalError from its destructor's caller (see STRIA_CHECK).
class CheckFailure {
 public:
  CheckFailure(const char* file, int line, const char* condition);
  [[noreturn]] ~CheckFailure() noexcept(false);
  template <typename T>
  CheckFailure& operator<<(const T& value) {
    stream_ << value;
    return *this;
  }

 private:
  std::ostringstream stream_;
};

}  // namespace internal
}  // namespace stria

// STRIA_CHECK(cond) << "optional detail";  throws stria::InternalError when cond is false.
#define STRIA_CHECK(condition) \
  if (condition) {             \
  } else                       \
    ::stria::internal::CheckFailure(__FILE__, __LINE__, #condition)

#define STRIA_CHECK_EQ(a, b) STRIA_CHECK((a) == (b)) << (a) << " vs " << (b) << " "
#define STRIA_CHECK_NE(a, b) STRIA_CHECK((a) != (b)) << (a) << " vs " << (b) << " "
#define STRIA_CHECK_LT(a, b) STRIA_CHECK((a) < (b)) << (a) << " vs " << (b) << " "
#define STRIA_CHECK_LE(a, b) STRIA_CHECK((a) <= (b)) << (a) << " vs " << (b) << " "
#define STRIA_CHECK_GT(a, b) STRIA_CHECK((a) > (b)) << (a) << " vs " << (b) << " "
#define STRIA_CHECK_GE(a, b) STRIA_CHECK((a) >= (b)) << (a) << " vs " << (b) << " "
