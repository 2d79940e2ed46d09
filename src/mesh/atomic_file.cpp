#include "mesh/atomic_file.h"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "mesh/errors.h"

namespace lcol {

void write_file_atomic(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) throw IoError(path, std::string("cannot write: ") + std::strerror(errno));
  const bool wrote = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size() && std::fflush(f) == 0;
  int err = wrote ? 0 : errno;
  const bool closed = std::fclose(f) == 0;
  if (wrote && !closed) err = errno;
  if (!wrote || !closed) {
    std::remove(tmp.c_str());
    throw IoError(path, std::string("write failed: ") + std::strerror(err));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    err = errno;
    std::remove(tmp.c_str());
    throw IoError(path, "cannot rename " + tmp + ": " + std::strerror(err));
  }
}

}  // namespace lcol
