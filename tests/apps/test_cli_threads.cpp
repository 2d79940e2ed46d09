// The executables' thread handling: which command lines ask for several libtorch threads (and
// so get OpenMP's passive waiting when lcollision-learn is run directly), and that the policy a
// user chose is kept.
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "cli_main.h"

namespace {

bool asks(std::vector<std::string> args) {
  args.insert(args.begin(), "lcollision-learn");
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  return lcol::cli::asks_for_threads(int(args.size()), argv.data());
}

}  // namespace

TEST(CliThreads, AsksForThreadsOnlyForMoreThanOne) {
  EXPECT_TRUE(asks({"train-detector", "--threads", "2", "--json"}));
  EXPECT_TRUE(asks({"evaluate", "--threads=16"}));
  EXPECT_TRUE(asks({"--threads", "1", "active", "--threads", "3"}));
  EXPECT_FALSE(asks({"train-detector", "--threads", "1"}));
  EXPECT_FALSE(asks({"augment", "--threads", "0"}));
  EXPECT_FALSE(asks({"augment", "--threads=1"}));
  EXPECT_FALSE(asks({"train-detector"}));
  EXPECT_FALSE(asks({"train-detector", "--threads"}));           // no value: CLI11 reports it
  EXPECT_FALSE(asks({"train-detector", "--threads", "2x"}));     // not a number: likewise
  // A scan, not a parse: a value that reads "--threads=2" counts too (the cost: one more start).
  EXPECT_TRUE(asks({"train-detector", "--out", "--threads=2"}));
}

TEST(CliThreads, PassiveWaitingUnlessTheUserChoseAPolicy) {
  unsetenv("OMP_WAIT_POLICY");
  lcol::cli::prefer_sleeping_openmp_threads();
  ASSERT_NE(std::getenv("OMP_WAIT_POLICY"), nullptr);
  EXPECT_STREQ(std::getenv("OMP_WAIT_POLICY"), "PASSIVE");
  setenv("OMP_WAIT_POLICY", "ACTIVE", 1);
  lcol::cli::prefer_sleeping_openmp_threads();
  EXPECT_STREQ(std::getenv("OMP_WAIT_POLICY"), "ACTIVE");
  unsetenv("OMP_WAIT_POLICY");
}
