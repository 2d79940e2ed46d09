// Shared by the libFuzzer targets: the readers take a path, so each input is written to an
// in-memory file (memfd, a regular file for fstat) and read back through /proc/self/fd/N.
// Files that need an extension (read_mesh, load_family) go to a per-process folder in
// /dev/shm (or $TMPDIR) instead.
//
// A target accepts only lcol::Error (the typed exceptions the CLI turns into one line)
// from a reader; anything else escapes and libFuzzer reports it as a crash. Errors must be
// one line and name the file; a mesh that is returned must be valid (finite coordinates,
// indices in range, at least one face).
#pragma once
#include <sys/mman.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>

#include "mesh/errors.h"
#include "mesh/io.h"
#include "mesh/mesh.h"

namespace lcol::fuzz {

[[noreturn]] inline void die(const std::string& why) {
  std::fprintf(stderr, "fuzz invariant violated: %s\n", why.c_str());
  std::abort();
}

// One in-memory file, rewritten for every input.
class MemFile {
 public:
  MemFile() {
    fd_ = memfd_create("lcol_fuzz", 0);
    if (fd_ < 0) die("memfd_create failed");
    path_ = "/proc/self/fd/" + std::to_string(fd_);
  }
  const std::string& write(const std::uint8_t* data, std::size_t size) {
    if (ftruncate(fd_, 0) != 0) die("ftruncate failed");
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = pwrite(fd_, data + done, size - done, off_t(done));
      if (n <= 0) die("pwrite failed");
      done += std::size_t(n);
    }
    return path_;
  }

 private:
  int fd_ = -1;
  std::string path_;
};

// A per-process scratch folder for files that need a name.
inline const std::filesystem::path& scratch_dir() {
  static const std::filesystem::path dir = [] {
    const char* base = std::getenv("LCOL_FUZZ_TMP");
    std::filesystem::path d = base                                          ? base
                              : std::filesystem::exists("/dev/shm")         ? "/dev/shm"
                                                                            : "/tmp";
    d /= "lcol_fuzz_" + std::to_string(getpid());
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline void write_file(const std::filesystem::path& p, const std::uint8_t* data, std::size_t size) {
  std::FILE* f = std::fopen(p.c_str(), "wb");
  if (!f) die("cannot write " + p.string());
  if (size && std::fwrite(data, 1, size, f) != size) die("short write " + p.string());
  std::fclose(f);
}

// The error contract: one line, naming the file it is about.
inline void check_error(const lcol::Error& e, const std::string& path) {
  const std::string w = e.what();
  if (w.empty()) die("empty error message");
  if (w.find('\n') != std::string::npos || w.find('\r') != std::string::npos)
    die("error message spans lines: " + w);
  if (w.size() > 4096) die("error message of " + std::to_string(w.size()) + " bytes");
  if (!path.empty() && w.rfind(path, 0) != 0 && w.find(path) == std::string::npos)
    die("error message does not name the file: " + w);
}

// The success contract.
inline void check_mesh(const lcol::TriMesh& m) {
  if (m.V.rows() == 0 || m.F.rows() == 0) die("mesh without vertices or faces returned");
  try {
    lcol::validate_mesh(m.V, m.F, "fuzz");
  } catch (const lcol::Error& e) {
    die(std::string("invalid mesh returned: ") + e.what());
  }
}

template <class Reader>
int read_one(const std::uint8_t* data, std::size_t size, Reader read) {
  static MemFile file;
  const std::string& path = file.write(data, size);
  try {
    check_mesh(read(path));
  } catch (const lcol::Error& e) {
    check_error(e, path);
  }
  return 0;
}

}  // namespace lcol::fuzz
