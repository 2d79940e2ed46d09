// Progress line for long-running commands: "what: done/total, rate/s, ETA" redrawn in place
// on a terminal (stderr is a TTY), silent otherwise so that logs stay clean.
#pragma once
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <string>
#include <thread>

namespace lcol::cli {

class Progress {
 public:
  Progress(std::string what, long long total, std::string unit)
      : what_(std::move(what)), unit_(std::move(unit)), total_(total),
        enabled_(isatty(STDERR_FILENO) != 0), start_(std::chrono::steady_clock::now()) {}
  ~Progress() { finish(); }
  void add(long long n = 1) { done_.fetch_add(n, std::memory_order_relaxed); }
  long long done() const { return done_.load(std::memory_order_relaxed); }
  bool enabled() const { return enabled_; }
  // Redraws at most 10 times a second; call from one thread.
  void draw(bool force = false) {
    if (!enabled_) return;
    const auto now = std::chrono::steady_clock::now();
    if (!force && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    const double s = std::chrono::duration<double>(now - start_).count();
    const long long d = done();
    const double rate = s > 0 ? d / s : 0;
    const double eta = rate > 0 ? (total_ - d) / rate : 0;
    std::fprintf(stderr, "\r%s: %lld/%lld %s, %.1f %s/s, ETA %.1f s   ", what_.c_str(), d, total_,
                 unit_.c_str(), rate, unit_.c_str(), eta);
    std::fflush(stderr);
    drawn_ = true;
    drawn_count_ = d;
  }
  void finish() {
    if (enabled_ && drawn_) {
      if (done() != drawn_count_) draw(true);  // the final count, unless the line shows it already
      std::fprintf(stderr, "\n");
      drawn_ = false;
    }
  }

 private:
  std::string what_, unit_;
  long long total_;
  bool enabled_;
  bool drawn_ = false;
  long long drawn_count_ = -1;
  std::atomic<long long> done_{0};
  std::chrono::steady_clock::time_point start_, last_{};
};

// Redraws a Progress from its own thread every 100 ms while alive (when the line is enabled),
// so that the workers, however many, never have to: works with --threads 1 too.
class ProgressTicker {
 public:
  explicit ProgressTicker(Progress& p) : p_(p) {
    if (p_.enabled())
      thread_ = std::thread([this] {
        while (!stop_.load()) {
          p_.draw();
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
        }
      });
  }
  ~ProgressTicker() {
    stop_.store(true);
    if (thread_.joinable()) thread_.join();
    p_.finish();
  }

 private:
  Progress& p_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace lcol::cli
