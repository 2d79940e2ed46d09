// A fresh, empty folder under the test temp dir (removed first if it exists).
#pragma once
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace lcol::test {

inline std::string fresh_temp_dir(const std::string& name) {
  const std::string d = ::testing::TempDir() + "/lcol_" + name;
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

}  // namespace lcol::test
