// Running the lcollision executable (LCOL_CLI, set by tests/CMakeLists.txt) from a test, as a
// user would: captured stdout+stderr and the exit status; run_cli_bounded also keeps them
// apart, bounds the wall time and reports the peak memory.
#pragma once
#include <gtest/gtest.h>
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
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

// ---- bounded runs: stdout and stderr apart, a wall-clock limit, peak memory ----

struct BoundedResult {
  int status = -1;          // exit status, or 128 + signal; -1 if it was killed on timeout
  bool timed_out = false;   // still running after the limit (killed with its process group)
  std::string out, err;     // stdout, stderr
  double seconds = 0;       // wall time
  long max_rss_mb = 0;      // peak resident memory of the command (ru_maxrss)
};

// Runs `LCOL_CLI args` (through /bin/sh, which execs it: the measured process is lcollision
// itself, or lcollision-learn that it execs) with stdout and stderr in temp files, killing
// it (its whole process group) after timeout_s seconds.
inline BoundedResult run_cli_bounded(const std::string& args, double timeout_s = 60) {
  BoundedResult r;
  std::string out_path = ::testing::TempDir() + "/lcol_cli_out_XXXXXX";
  std::string err_path = ::testing::TempDir() + "/lcol_cli_err_XXXXXX";
  const int out_fd = mkstemp(out_path.data());
  const int err_fd = mkstemp(err_path.data());
  if (out_fd < 0 || err_fd < 0) {
    ADD_FAILURE() << "mkstemp failed";
    return r;
  }
  const std::string cmd = "exec " + std::string(LCOL_CLI) + " " + args;
  const auto t0 = std::chrono::steady_clock::now();
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
    dup2(out_fd, 1);
    dup2(err_fd, 2);
    const int in = open("/dev/null", O_RDONLY);
    if (in >= 0) dup2(in, 0);
    execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out_fd);
  close(err_fd);
  int st = 0;
  struct rusage ru {};
  for (;;) {
    const pid_t w = wait4(pid, &st, WNOHANG, &ru);
    if (w == pid) break;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (w < 0 || elapsed > timeout_s) {
      r.timed_out = w >= 0;
      kill(-pid, SIGKILL);
      kill(pid, SIGKILL);
      wait4(pid, &st, 0, &ru);
      break;
    }
    usleep(5000);
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.max_rss_mb = ru.ru_maxrss / 1024;
  if (!r.timed_out) r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  auto slurp = [](const std::string& path) {
    std::string s;
    if (FILE* f = std::fopen(path.c_str(), "rb")) {
      char buf[4096];
      size_t n;
      while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) s.append(buf, n);
      std::fclose(f);
    }
    std::remove(path.c_str());
    return s;
  };
  r.out = slurp(out_path);
  r.err = slurp(err_path);
  return r;
}

// Bad input, strictly: within timeout_s, a non-zero exit that is not a signal, nothing on
// stdout, exactly one line "lcollision: error: ..." on stderr (not "out of memory": input
// must be rejected before a big allocation), and at most max_rss_mb of memory.
inline BoundedResult expect_bounded_one_line_error(const std::string& args, const std::string& what,
                                                   double timeout_s = 60, long max_rss_mb = 512) {
  const BoundedResult r = run_cli_bounded(args, timeout_s);
  const std::string tag = what + " (" + args + ")";
  EXPECT_FALSE(r.timed_out) << tag << ": still running after " << timeout_s << " s";
  EXPECT_NE(r.status, 0) << tag << ": " << r.err;
  EXPECT_LT(r.status, 128) << tag << " crashed (signal " << r.status - 128 << "): " << r.err;
  EXPECT_EQ(r.out, "") << tag;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << tag << ": " << r.err;
  EXPECT_EQ(r.err.rfind("lcollision: error: ", 0), 0u) << tag << ": " << r.err;
  EXPECT_EQ(r.err.find("out of memory"), std::string::npos) << tag << ": " << r.err;
  EXPECT_LT(r.err.size(), 2048u) << tag << ": a " << r.err.size() << "-byte message";
  EXPECT_LE(r.max_rss_mb, max_rss_mb) << tag << ": peak memory " << r.max_rss_mb << " MiB";
  return r;
}

}  // namespace lcol::test
