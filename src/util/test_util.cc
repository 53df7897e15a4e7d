#include "util/test_util.h"

#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>

namespace stria {

std::mt19937_64& TestRng() {
  static std::mt19937_64 rng(kTestSeed);
  return rng;
}

std::string SourceDir() {
  const char* value = std::getenv("STRIA_SOURCE_DIR");
  return value != nullptr ? value : STRIA_SOURCE_DIR_DEFAULT;
}

std::string SharedDatasetsDir() {
  namespace fs = std::filesystem;
  const char* shared = std::getenv("STRIA_SHARED_DIR");
  const fs::path base = shared != nullptr ? fs::path(shared) : fs::path(SourceDir()) / ".." / "shared";
  const fs::path datasets = base / "datasets";
  std::error_code error;
  return fs::is_directory(datasets, error) ? fs::weakly_canonical(datasets).string() : std::string();
}

std::string MakeTestFolder() {
  namespace fs = std::filesystem;
  const testing::TestInfo* info = testing::UnitTest::GetInstance()->current_test_info();
  std::string name = "stria_test";
  if (info != nullptr) name += std::string("_") + info->test_suite_name() + "_" + info->name();
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  const fs::path folder = fs::temp_directory_path() / name;
  fs::remove_all(folder);
  fs::create_directories(folder);
  return folder.string();
}

}  // namespace stria
