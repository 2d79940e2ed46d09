// Keeping two runs from writing one output at once (an advisory lock, held for the run).
//
// Conventions: a folder output (resolve --out DIR, train-embedding --out DIR, ...) is locked
// itself; a file output (train-detector --out FILE, ...) through a hidden sidecar
// ".FILE.lock" beside it, removed when the lock is released (one left by a killed run is
// harmless: the kernel drops a dead process's locks, and the next run reuses the file). The
// lock is flock(2), non-blocking: a second run is refused at once, never made to wait. Locks
// are not inherited by child processes (the demo runs each stage as one).
#pragma once
#include <string>

namespace lcol {

class OutputLock {
 public:
  // Locks `path` (a folder that exists, or a file whose folder exists). Throws IoError naming
  // `path` ("in use by another run ...") when another process holds the lock, or when the lock
  // cannot be taken (the folder is missing or read-only).
  explicit OutputLock(const std::string& path);
  ~OutputLock();
  OutputLock(const OutputLock&) = delete;
  OutputLock& operator=(const OutputLock&) = delete;

 private:
  int fd_ = -1;
  std::string sidecar_;  // empty for a folder
};

}  // namespace lcol
