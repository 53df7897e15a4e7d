// Helpers for Stria's tests (linked into test binaries only, through stria_test_main).
#pragma once

#include <random>
#include <string>

#include "util/error.h"

namespace stria {

// The seed every test starts from (test_main.cc reseeds before each test).
inline constexpr unsigned kTestSeed = 20261215;

// A generator reseeded to kTestSeed before each test.
std::mt19937_64& TestRng();

// The folder ../shared/datasets beside the source tree (STRIA_SHARED_DIR overrides ../shared), or an empty
// string when it is absent. Tests that need it call GTEST_SKIP() with the reason when it is empty.
std::string SharedDatasetsDir();

// A fresh empty folder under the system temporary folder, named after the running test. It is emptied when
// the test starts and kept afterwards, for inspection after a failure.
std::string MakeTestFolder();

// Runs `f` and returns the message of the InputError it throws, or "(no InputError thrown)": for tests that
// check what an operator would read.
template <typename F>
std::string InputErrorText(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError thrown)";
}

// The source tree's root (from STRIA_SOURCE_DIR, set by CTest).
std::string SourceDir();

// True in an AddressSanitizer build (the second pass of tools/run-tests). There a test may use a smaller input
// (fewer poses, views or trials, no supersampling) with the same asserts where they still hold: that pass checks
// memory safety, and the Release pass runs every accuracy check at full size.
// STRIA_SANITIZED_BUILD is defined by the build (STRIA_SANITIZE) for GCC and Clang alike.
#ifdef STRIA_SANITIZED_BUILD
inline constexpr bool kSanitizedBuild = true;
#else
inline constexpr bool kSanitizedBuild = false;
#endif

}  // namespace stria
