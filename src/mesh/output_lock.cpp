#include "mesh/output_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "mesh/errors.h"

namespace lcol {

namespace {
[[noreturn]] void busy(const std::string& path) {
  throw IoError(path, "in use by another run (another lcollision process is writing it); wait for it to "
                      "end, or choose another output");
}
}  // namespace

OutputLock::OutputLock(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
    if (fd_ < 0) throw IoError(path, std::string("cannot lock the output folder: ") + std::strerror(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      ::close(fd_);
      fd_ = -1;
      if (err == EWOULDBLOCK) busy(path);
      throw IoError(path, std::string("cannot lock the output folder: ") + std::strerror(err));
    }
    return;
  }
  const fs::path p(path);
  sidecar_ = (p.parent_path() / ("." + p.filename().string() + ".lock")).string();
  // The sidecar can be removed by its holder between our open and our lock: then the lock is on
  // a file no longer at that name, and the next run would lock a new one. Take it again until
  // the locked file is the one at the name.
  for (int attempt = 0; attempt < 100; ++attempt) {
    fd_ = ::open(sidecar_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ < 0) throw IoError(path, "cannot lock the output (" + sidecar_ + "): " + std::strerror(errno));
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0) {
      const int err = errno;
      ::close(fd_);
      fd_ = -1;
      if (err == EWOULDBLOCK) busy(path);
      throw IoError(path, "cannot lock the output (" + sidecar_ + "): " + std::strerror(err));
    }
    struct stat held {}, named {};
    if (::fstat(fd_, &held) == 0 && ::stat(sidecar_.c_str(), &named) == 0 && held.st_ino == named.st_ino &&
        held.st_dev == named.st_dev)
      return;
    ::close(fd_);
    fd_ = -1;
  }
  busy(path);
}

OutputLock::~OutputLock() {
  if (fd_ < 0) return;
  if (!sidecar_.empty()) ::unlink(sidecar_.c_str());  // while still held: see the constructor
  ::close(fd_);
}

}  // namespace lcol
