#include "mesh/input_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>

#include "mesh/errors.h"

namespace lcol {

namespace {
std::string refusal(const char* kind, const std::string& what) {
  return what.empty() ? std::string(kind) : std::string(kind) + ", not " + what;
}
}  // namespace

InputFile::InputFile(const std::string& path, const std::string& what) : path_(path) {
  // O_NONBLOCK: opening a FIFO for reading returns at once instead of waiting for a writer.
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int err = errno;
    if (err == EISDIR) throw IoError(path, refusal("is a folder", what));
    throw IoError(path, std::string("cannot open: ") + std::strerror(err));
  }
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const bool folder = S_ISDIR(st.st_mode);
    ::close(fd);
    throw IoError(path, refusal(folder ? "is a folder" : "not a regular file", what));
  }
  // A regular file never blocks; clear the flag so that reads behave as usual.
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  file_ = ::fdopen(fd, "rb");
  if (!file_) {
    const int err = errno;
    ::close(fd);
    throw IoError(path, std::string("cannot open: ") + std::strerror(err));
  }
  size_ = std::uint64_t(st.st_size);
}

InputFile::~InputFile() {
  if (file_) std::fclose(file_);
}

InputFile::InputFile(InputFile&& other) noexcept
    : path_(std::move(other.path_)), file_(std::exchange(other.file_, nullptr)), size_(other.size_) {}

InputFile& InputFile::operator=(InputFile&& other) noexcept {
  if (this != &other) {
    if (file_) std::fclose(file_);
    path_ = std::move(other.path_);
    file_ = std::exchange(other.file_, nullptr);
    size_ = other.size_;
  }
  return *this;
}

std::size_t InputFile::read(void* dst, std::size_t n) {
  const std::size_t got = n == 0 ? 0 : std::fread(dst, 1, n, file_);
  if (got < n && std::ferror(file_)) throw IoError(path_, std::string("read failed: ") + std::strerror(errno));
  return got;
}

std::string InputFile::read_all() {
  std::string out;
  out.reserve(size_t(size_));
  char buf[1 << 16];
  for (std::size_t n; (n = read(buf, sizeof buf)) > 0;) out.append(buf, n);
  return out;
}

std::string read_input_file(const std::string& path, const std::string& what) {
  return InputFile(path, what).read_all();
}

void require_regular_file(const std::string& path, const std::string& what) { InputFile(path, what); }

}  // namespace lcol
