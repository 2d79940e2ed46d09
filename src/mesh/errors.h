// Typed exceptions of lcollision. Every error that bad input can cause is one of these;
// the CLI turns them into a one-line message and a non-zero exit.
#pragma once
#include <cstdint>
#include <stdexcept>
#include <string>

namespace lcol {

// Base of every lcollision exception.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// Malformed file content. `file` is the path, `line` the 1-based line (0 when the format
// is binary or the position is not a line), `detail` what was expected and what was found.
// what() reads "FILE:LINE: DETAIL" (or "FILE: DETAIL" when line == 0).
class ParseError : public Error {
 public:
  ParseError(std::string file, std::int64_t line, std::string detail);
  const std::string& file() const { return file_; }
  std::int64_t line() const { return line_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string file_;
  std::int64_t line_;
  std::string detail_;
};

// A file that cannot be opened, read or written.
class IoError : public Error {
 public:
  IoError(const std::string& file, const std::string& detail)
      : Error(file + ": " + detail), file_(file), detail_(detail) {}
  const std::string& file() const { return file_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string file_;
  std::string detail_;
};

// Meshes of a family disagree in topology (vertex count or face list), or a mesh does not
// match the topology an object was built for.
class TopologyError : public Error {
 public:
  explicit TopologyError(const std::string& what) : Error(what) {}
};

// An argument with the wrong shape or value (NaN coordinates, index out of range, ...).
class InvalidArgument : public Error {
 public:
  explicit InvalidArgument(const std::string& what) : Error(what) {}
};

}  // namespace lcol
