// Running the lcollision executable (LCOL_CLI, set by tests/CMakeLists.txt) from a test, as a
// user would: captured stdout+stderr and the exit status.
#pragma once
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace lcol::test {

struct CmdResult {
  int status = -1;  // exit status, or 128 + signal
  std::string out;  // stdout and stderr
};

inline CmdResult run_cli(const std::string& args) {
  const std::string cmd = std::string(LCOL_CLI) + " " + args + " 2>&1";
  CmdResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return r;
}

// Bad input: a non-zero exit without a crash and exactly one line "lcollision: error: ...".
inline void expect_one_line_error(const std::string& args, const std::string& what = "") {
  const CmdResult r = run_cli(args);
  const std::string tag = what.empty() ? args : what;
  EXPECT_NE(r.status, 0) << tag << ": " << r.out;
  EXPECT_LT(r.status, 128) << tag << " crashed: " << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << tag << ": " << r.out;
  EXPECT_EQ(r.out.rfind("lcollision: error: ", 0), 0u) << tag << ": " << r.out;
}

}  // namespace lcol::test
