// Opening an input file without ever waiting for it. Every reader of lcollision opens its
// inputs (meshes, JSON, model and detector files, the body's assets, ...) through these, so
// that a FIFO, socket or device named as an input is refused at once, never waited on: plain
// open() of a FIFO blocks until a writer appears, which hung commands forever.
//
// The file is opened with O_NONBLOCK and checked with fstat on that descriptor, then read
// through it: no other file can be swapped in between the check and the read. A library that
// opens files by name itself (HDF5) is given "/proc/self/fd/N" of a checked InputFile, which
// reopens that same file (data/samples.cpp). require_regular_file checks a name only (a
// family's listing, where the file is read later through an InputFile anyway).
//
// Errors (IoError, what() "PATH: DETAIL"):
//   "cannot open: <strerror>"                 missing or unreadable
//   "is a folder, not WHAT"                   a directory ("is a folder" when WHAT is empty)
//   "not a regular file, not WHAT"            a FIFO, socket or device ("not a regular file")
//   "read failed: <strerror>"                 an I/O error while reading
#pragma once
#include <cstdint>
#include <cstdio>
#include <string>

namespace lcol {

// A regular file open for reading (binary). Move-only; closes on destruction.
class InputFile {
 public:
  // `what` names what the file should be ("a mesh file", "an lcollision detector"), for the
  // messages above; may be empty.
  explicit InputFile(const std::string& path, const std::string& what = {});
  ~InputFile();
  InputFile(InputFile&& other) noexcept;
  InputFile& operator=(InputFile&& other) noexcept;
  InputFile(const InputFile&) = delete;
  InputFile& operator=(const InputFile&) = delete;

  std::FILE* get() const { return file_; }
  const std::string& path() const { return path_; }
  // Size in bytes when it was opened (fstat).
  std::uint64_t size() const { return size_; }
  // Reads up to n bytes into dst; returns how many (fewer only at the end). Throws IoError on
  // a read error.
  std::size_t read(void* dst, std::size_t n);
  // The rest of the file.
  std::string read_all();

 private:
  std::string path_;
  std::FILE* file_ = nullptr;
  std::uint64_t size_ = 0;
};

// The whole file as bytes (see InputFile for the errors).
std::string read_input_file(const std::string& path, const std::string& what = {});

// Throws the errors above unless `path` is an openable regular file; opens and closes it
// without blocking. For a library that then opens the file by name itself.
void require_regular_file(const std::string& path, const std::string& what = {});

}  // namespace lcol
