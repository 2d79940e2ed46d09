// Internal helpers shared by the OBJ, PLY and OFF readers (not part of the public API):
// a bounded, buffered line reader that can also hand out raw bytes (binary PLY), a
// whitespace tokenizer, strict number parsing and the polygon fan split. The out-of-line
// parts are defined in io.cpp.
#pragma once
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

#include "mesh/errors.h"
#include "mesh/input_file.h"

namespace lcol::detail {

// Reads a file in chunks. Lines are returned without their terminator ("\n" or "\r\n") as
// views into an internal buffer that stays valid until the next call. A line longer than
// kMaxLine bytes throws ParseError after at most kMaxLine + kChunk bytes were buffered, so
// memory stays bounded whatever the file holds.
class LineReader {
 public:
  static constexpr std::size_t kMaxLine = std::size_t(1) << 20;  // 1 MiB
  static constexpr std::size_t kChunk = std::size_t(1) << 16;    // 64 KiB per fread

  // Throws IoError if the file cannot be opened or is not a regular file (InputFile: a FIFO
  // is refused at once, never waited on).
  // `what` names the kind of file in those messages.
  explicit LineReader(std::string path, const std::string& what = "a mesh file");
  LineReader(const LineReader&) = delete;
  LineReader& operator=(const LineReader&) = delete;

  // Next line; false at the end of the file. Counts lines for line().
  bool next_line(std::string_view& line);

  // Copies up to n raw bytes (after the last line returned); returns how many were copied
  // (fewer only at the end of the file).
  std::size_t read_bytes(void* dst, std::size_t n);
  // Skips up to n raw bytes; returns how many were skipped.
  std::uint64_t skip_bytes(std::uint64_t n);

  const std::string& path() const { return path_; }
  std::uint64_t file_size() const { return size_; }
  // Bytes of the file not yet handed out by next_line/read_bytes/skip_bytes.
  std::uint64_t bytes_left() const { return size_ > consumed_ ? size_ - consumed_ : 0; }
  // Byte offset of the next unread byte.
  std::uint64_t offset() const { return consumed_; }
  // 1-based number of the last line returned (0 before the first).
  std::int64_t line() const { return line_; }

  // Throws ParseError(path, line(), detail).
  [[noreturn]] void fail(const std::string& detail) const;
  // Throws ParseError(path, 0, detail): for positions that are not lines (binary data).
  [[noreturn]] void fail_binary(const std::string& detail) const;

 private:
  bool fill();  // appends one chunk to the buffer; false at end of file

  std::string path_;
  InputFile file_;
  std::vector<char> buf_;
  std::size_t begin_ = 0, end_ = 0;  // unread bytes are buf_[begin_, end_)
  std::uint64_t size_ = 0, consumed_ = 0;
  std::int64_t line_ = 0;
  bool eof_ = false;
};

// Splits a line into tokens separated by blanks (space, tab, \v, \f, \r).
class Tokenizer {
 public:
  explicit Tokenizer(std::string_view s) : s_(s) {}
  bool next(std::string_view& token) {
    while (pos_ < s_.size() && is_blank(s_[pos_])) ++pos_;
    if (pos_ == s_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < s_.size() && !is_blank(s_[pos_])) ++pos_;
    token = s_.substr(start, pos_ - start);
    return true;
  }
  // True if nothing but blanks is left.
  bool at_end() {
    while (pos_ < s_.size() && is_blank(s_[pos_])) ++pos_;
    return pos_ == s_.size();
  }
  static bool is_blank(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
  }

 private:
  std::string_view s_;
  std::size_t pos_ = 0;
};

// The part of a line before a '#' comment.
inline std::string_view strip_comment(std::string_view line) {
  const std::size_t hash = line.find('#');
  return hash == std::string_view::npos ? line : line.substr(0, hash);
}

// Printable, quoted and shortened copy of a token for error messages ('abc', '\x00...').
std::string quote(std::string_view token);

// The whole token must be a decimal integer (optional sign). False on garbage or overflow.
inline bool parse_int(std::string_view t, std::int64_t& out) {
  const char* b = t.data();
  const char* e = b + t.size();
  if (b != e && *b == '+') ++b;
  auto [p, ec] = std::from_chars(b, e, out);
  return ec == std::errc() && p == e && b != e;
}

enum class NumberStatus { kOk, kGarbage, kNotFinite };
// The whole token must be a floating-point number. NaN and infinities (also values that
// overflow a double) give kNotFinite; underflow rounds to zero or a subnormal.
NumberStatus parse_double(std::string_view t, double& out);

// Parses a finite coordinate or calls in.fail() with "expected a number, found 'x'" or
// "coordinate is not finite (nan)".
double parse_coordinate(std::string_view t, const LineReader& in);

// Appends the fan triangulation (c0, ci, ci+1) of a polygon with n >= 3 corners.
inline void append_fan(std::vector<int>& tris, const int* corners, std::size_t n) {
  for (std::size_t i = 1; i + 1 < n; ++i) {
    tris.push_back(corners[0]);
    tris.push_back(corners[i]);
    tris.push_back(corners[i + 1]);
  }
}

// Capacity to reserve for `count` items announced by a header when `bytes_left` bytes of
// text remain: every item needs at least two bytes, so a lying header cannot make a reader
// allocate more than the file could hold.
inline std::size_t safe_reserve(std::uint64_t count, std::uint64_t bytes_left) {
  const std::uint64_t cap = bytes_left / 2;
  return std::size_t(count < cap ? count : cap);
}

}  // namespace lcol::detail
