// A fresh, empty folder under the test temp dir (removed first if it exists). The name
// carries the process id: ctest -j runs tests of one binary in parallel processes, and
// each must not see the others' files.
#pragma once
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <string>

namespace lcol::test {

inline std::string fresh_temp_dir(const std::string& name) {
  const std::string d =
      ::testing::TempDir() + "/lcol_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace lcol::test
