// The main() of every Stria test binary: GoogleTest, plus a listener that reseeds the C and C++ PRNGs before
// each test so that a test's random draws do not depend on which tests ran before it.
#include <cstdlib>

#include <gtest/gtest.h>

#include "util/test_util.h"

namespace {

class ReseedListener : public testing::EmptyTestEventListener {
  void OnTestStart(const testing::TestInfo& /*info*/) override {
    std::srand(stria::kTestSeed);
    stria::TestRng().seed(stria::kTestSeed);
  }
};

}  // namespace

int main(int argc, char** argv) {
  testing::InitGoogleTest(&argc, argv);
  testing::UnitTest::GetInstance()->listeners().Append(new ReseedListener);
  return RUN_ALL_TESTS();
}
