// Options structs in Stria have `std::string Check() const`: it returns the first violated constraint, in a
// sentence that names the field, its value and the bound ("min_contrast = -1; must be >= 0"), or an empty
// string when the options are valid. ThrowIfInvalid() turns a violation into an InputError.
//
//   std::string GrayDecodeOptions::Check() const {
//     STRIA_CHECK_OPTION_GE(min_contrast, 0.0);
//     STRIA_CHECK_OPTION_LT(min_contrast, 1.0);
//     return {};
//   }
//   ... in the algorithm:  ThrowIfInvalid(options, "GrayDecodeOptions");
#pragma once

#include <sstream>
#include <string>

#include "util/error.h"

namespace stria {

// Throws InputError("<name>: <violation>") when options.Check() reports a violation. Options usually come
// from the command line or a config file, so a violation is the operator's to fix, not a bug.
template <typename Options>
void ThrowIfInvalid(const Options& options, const char* name) {
  const std::string violation = options.Check();
  if (!violation.empty()) ThrowInputError(name, violation, "Fix the option and run again");
}

}  // namespace stria

#define STRIA_OPTION_FAIL_(a, op, b)                                          \
  do {                                                                        \
    std::ostringstream stria_option_stream_;                                  \
    stria_option_stream_ << #a << " = " << (a) << "; must be " #op " " << (b); \
    return stria_option_stream_.str();                                        \
  } while (false)

#define STRIA_CHECK_OPTION_GT(a, b) \
  if (!((a) > (b))) STRIA_OPTION_FAIL_(a, >, b)
#define STRIA_CHECK_OPTION_GE(a, b) \
  if (!((a) >= (b))) STRIA_OPTION_FAIL_(a, >=, b)
#define STRIA_CHECK_OPTION_LT(a, b) \
  if (!((a) < (b))) STRIA_OPTION_FAIL_(a, <, b)
#define STRIA_CHECK_OPTION_LE(a, b) \
  if (!((a) <= (b))) STRIA_OPTION_FAIL_(a, <=, b)
#define STRIA_CHECK_OPTION(condition, text) \
  if (!(condition)) return std::string(text)
