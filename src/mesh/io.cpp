// Mesh readers and writers (OBJ, PLY, OFF) and validate_mesh. See io.h for the contract.
//
// All readers pull the file through detail::LineReader, which never buffers more than about
// 1 MiB + 64 KiB whatever the file holds, and collect coordinates and triangles in flat
// vectors that are copied into a TriMesh at the end. Counts announced by a header are
// trusted for reserving memory only as far as the remaining file size can back them.
#include "mesh/io.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>

#include "mesh/errors.h"
#include "mesh/reader_util.h"

namespace lcol {

namespace fs = std::filesystem;

// ======================================================================================
// Shared reader helpers (declared in reader_util.h)
// ======================================================================================
namespace detail {

LineReader::LineReader(std::string path, const std::string& what) : path_(std::move(path)), file_(path_, what) {
  // InputFile opens without blocking: a FIFO (or another special file) named as a mesh is
  // refused at once instead of waiting forever for a writer.
  size_ = file_.size();
  buf_.resize(kChunk);
}

void LineReader::fail(const std::string& detail) const { throw ParseError(path_, line_, detail); }
void LineReader::fail_binary(const std::string& detail) const {
  throw ParseError(path_, 0, detail);
}

bool LineReader::fill() {
  if (eof_) return false;
  if (begin_ > 0) {  // move the unread tail to the front
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (buf_.size() - end_ < kChunk) {
    // Only a line still being assembled occupies the buffer, and next_line() gives up once
    // it exceeds kMaxLine, so the buffer never grows past kMaxLine + 2 * kChunk.
    buf_.reserve(std::min(std::max(2 * buf_.size(), end_ + kChunk), kMaxLine + 2 * kChunk));
    buf_.resize(end_ + kChunk);
  }
  const std::size_t n = file_.read(buf_.data() + end_, buf_.size() - end_);
  if (n == 0) {
    eof_ = true;
    return false;
  }
  end_ += n;
  return true;
}

bool LineReader::next_line(std::string_view& line) {
  std::size_t scanned = 0;  // bytes of the current line already searched for '\n'
  for (;;) {
    const char* start = buf_.data() + begin_;
    const std::size_t avail = end_ - begin_;
    const void* nl = std::memchr(start + scanned, '\n', avail - scanned);
    std::size_t len, used;
    if (nl) {
      len = std::size_t(static_cast<const char*>(nl) - start);
      used = len + 1;
    } else {
      scanned = avail;
      if (scanned > kMaxLine + 1) {  // +1: a final '\r' does not count
        ++line_;
        fail("line longer than " + std::to_string(kMaxLine) + " bytes");
      }
      if (fill()) continue;
      if (avail == 0) return false;
      start = buf_.data() + begin_;
      len = used = avail;  // last line without terminator
    }
    ++line_;
    if (len > 0 && start[len - 1] == '\r') --len;
    if (len > kMaxLine) fail("line longer than " + std::to_string(kMaxLine) + " bytes");
    line = std::string_view(start, len);
    begin_ += used;
    consumed_ += used;
    return true;
  }
}

std::size_t LineReader::read_bytes(void* dst, std::size_t n) {
  auto* out = static_cast<unsigned char*>(dst);
  std::size_t got = 0;
  while (got < n) {
    if (begin_ == end_ && !fill()) break;
    const std::size_t k = std::min(n - got, end_ - begin_);
    std::memcpy(out + got, buf_.data() + begin_, k);
    begin_ += k;
    consumed_ += k;
    got += k;
  }
  return got;
}

std::uint64_t LineReader::skip_bytes(std::uint64_t n) {
  const std::uint64_t k = std::min(n, bytes_left());
  const std::uint64_t buffered = std::min<std::uint64_t>(k, end_ - begin_);
  begin_ += std::size_t(buffered);
  consumed_ += buffered;
  if (k > buffered) {
    if (fseeko(file_.get(), off_t(k - buffered), SEEK_CUR) != 0)
      throw IoError(path_, std::string("seek error: ") + std::strerror(errno));
    consumed_ += k - buffered;
  }
  return k;
}

std::string quote(std::string_view token) {
  constexpr std::size_t kMax = 40;
  std::string out = "'";
  for (std::size_t i = 0; i < token.size() && i < kMax; ++i) {
    const unsigned char c = static_cast<unsigned char>(token[i]);
    if (c >= 0x20 && c < 0x7f && c != '\'') {
      out += char(c);
    } else {
      char hex[8];
      std::snprintf(hex, sizeof hex, "\\x%02x", c);
      out += hex;
    }
  }
  if (token.size() > kMax) out += "...";
  return out + "'";
}

NumberStatus parse_double(std::string_view t, double& out) {
  const char* b = t.data();
  const char* e = b + t.size();
  if (b != e && *b == '+') ++b;  // from_chars rejects a leading '+'
  if (b == e) return NumberStatus::kGarbage;
  auto [p, ec] = std::from_chars(b, e, out, std::chars_format::general);
  if (p != e) return NumberStatus::kGarbage;
  if (ec == std::errc::result_out_of_range) {
    // Overflow (reported as not finite) or underflow (accepted: rounds to 0/subnormal).
    const std::string copy(b, e);
    out = std::strtod(copy.c_str(), nullptr);
  } else if (ec != std::errc()) {
    return NumberStatus::kGarbage;
  }
  return std::isfinite(out) ? NumberStatus::kOk : NumberStatus::kNotFinite;
}

double parse_coordinate(std::string_view t, const LineReader& in) {
  double v = 0;
  switch (parse_double(t, v)) {
    case NumberStatus::kOk:
      return v;
    case NumberStatus::kNotFinite:
      in.fail("coordinate is not finite (" + std::string(t.substr(0, 40)) + ")");
    case NumberStatus::kGarbage:
      break;
  }
  in.fail("expected a number, found " + quote(t));
}

}  // namespace detail

namespace {

using detail::LineReader;
using detail::NumberStatus;
using detail::quote;
using detail::strip_comment;
using detail::Tokenizer;

constexpr std::int64_t kMaxIndex = std::numeric_limits<int>::max();

// Rejects an empty file.
void require_not_empty(const LineReader& in) {
  if (in.file_size() == 0) in.fail_binary("file is empty");
}

// Requires a number (anything parse_double accepts, NaN included) for a value the reader
// does not use, e.g. a vertex colour; garbage is still an error.
void require_number(std::string_view t, const LineReader& in) {
  double ignored;
  if (detail::parse_double(t, ignored) == NumberStatus::kGarbage)
    in.fail("expected a number, found " + quote(t));
}

// Checks the collected data and copies it into a TriMesh.
TriMesh finish_mesh(const LineReader& in, const std::vector<double>& coords,
                    const std::vector<int>& tris) {
  if (coords.empty()) in.fail_binary("no vertices");
  if (tris.empty()) in.fail_binary("no faces");
  TriMesh m;
  m.V = Eigen::Map<const Vertices>(coords.data(), Eigen::Index(coords.size() / 3), 3);
  m.F = Eigen::Map<const Faces>(tris.data(), Eigen::Index(tris.size() / 3), 3);
  return m;
}

// Reads a non-negative count; `what` names it in messages.
std::uint64_t parse_count(std::string_view tok, const char* what, const LineReader& in) {
  std::int64_t v;
  if (!detail::parse_int(tok, v)) in.fail(std::string("invalid ") + what + " " + quote(tok));
  if (v < 0) in.fail(std::string("negative ") + what + " " + std::to_string(v));
  return std::uint64_t(v);
}

std::string too_few_corners(std::size_t n) {
  return "face has " + std::to_string(n) + " corner" + (n == 1 ? "" : "s") +
         ", expected at least 3";
}

// "truncated: expected 2161 vertices, file ends after 1000"
std::string truncated(std::uint64_t expected, const std::string& what, std::uint64_t got) {
  return "truncated: expected " + std::to_string(expected) + " " + what + ", file ends after " +
         std::to_string(got);
}

// A 0-based vertex index read from PLY/OFF must lie in [0, num_vertices).
bool index_in_range(std::int64_t v, std::int64_t num_vertices) {
  return v >= 0 && v < num_vertices && v <= kMaxIndex;
}
std::string index_out_of_range(std::int64_t v, std::int64_t num_vertices) {
  return "vertex index " + std::to_string(v) + " out of range [0, " + std::to_string(num_vertices) +
         ")";
}

// A vertex index that occurs more than once among a face's corners, or -1. Such a face has
// a corner with no area and no edges of its own: the detector's vertex-sharing tests and the
// ACAP features assume three distinct corners, so it is rejected (found by fuzzing:
// `f 1 4 1` read an out-of-bounds vertex in the detector). O(n log n) for long polygons.
std::int64_t repeated_corner(const std::vector<int>& corners) {
  const std::size_t n = corners.size();
  if (n <= 16) {
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = i + 1; j < n; ++j)
        if (corners[i] == corners[j]) return corners[i];
    return -1;
  }
  std::vector<int> sorted(corners);
  std::sort(sorted.begin(), sorted.end());
  const auto it = std::adjacent_find(sorted.begin(), sorted.end());
  return it == sorted.end() ? -1 : *it;
}
// `base`: 1 for OBJ (1-based indices in the file), 0 for PLY and OFF.
std::string repeated_corner_message(std::int64_t v, int base) {
  return "face repeats vertex index " + std::to_string(v + base) +
         " (a face needs distinct corners)";
}

// ======================================================================================
// OBJ
// ======================================================================================

// Statements that carry no triangle geometry; skipped.
bool is_ignored_obj_statement(std::string_view k) {
  static constexpr std::string_view kIgnored[] = {
      "vn",         "vt",        "vp",    "g",        "o",       "s",      "usemtl",
      "mtllib",     "l",         "p",     "mg",       "lod",     "usemap", "maplib",
      "shadow_obj", "trace_obj", "bevel", "c_interp", "d_interp"};
  return std::find(std::begin(kIgnored), std::end(kIgnored), k) != std::end(kIgnored);
}

// Parses the vertex part of a face corner `i`, `i/j`, `i//k` or `i/j/k`. The texture and
// normal parts are not used, but must be integers when present; empty ones (`i//`, `i/`,
// as some exporters write them) are accepted.
std::int64_t parse_obj_corner(std::string_view corner, const LineReader& in) {
  auto bad = [&]() -> std::int64_t {
    in.fail("invalid face corner " + quote(corner) + " (expected i, i/j, i//k or i/j/k)");
  };
  std::string_view c = corner;
  std::size_t slash = c.find('/');
  std::int64_t v, ignored;
  if (!detail::parse_int(c.substr(0, slash), v)) bad();
  for (int part = 0; slash != std::string_view::npos; ++part) {
    if (part == 2) bad();  // a third slash
    c.remove_prefix(slash + 1);
    slash = c.find('/');
    const std::string_view p = c.substr(0, slash);
    if (!p.empty() && !detail::parse_int(p, ignored)) bad();
  }
  if (v == 0) in.fail("face index 0 (OBJ indices start at 1)");
  return v;
}

}  // namespace

// True when the last character other than blanks is a backslash.
static bool ends_with_backslash(std::string_view line) {
  const std::size_t last = line.find_last_not_of(" \t\r\v\f");
  return last != std::string_view::npos && line[last] == '\\';
}

TriMesh read_obj(const std::string& path) {
  LineReader in(path);
  require_not_empty(in);

  std::vector<double> coords;
  std::vector<int> tris;
  std::vector<int> corners;
  // Faces that referred to vertices not yet defined: (line, largest 1-based index). Checked
  // once every vertex is known; normally empty because `v` lines come first.
  std::vector<std::pair<std::int64_t, std::int64_t>> forward_refs;

  std::string_view line, tok;
  std::string joined;  // a statement continued over several lines
  while (in.next_line(line)) {
    line = strip_comment(line);
    // A backslash at the end of a line (before any comment) continues the statement on the
    // next line, as the OBJ specification allows; errors name the line where it ends.
    if (ends_with_backslash(line)) {
      joined.assign(line.substr(0, line.find_last_of('\\')));
      std::string_view more;
      for (bool go = true; go;) {
        if (!in.next_line(more)) break;
        more = strip_comment(more);
        go = ends_with_backslash(more);
        joined += ' ';
        joined.append(go ? more.substr(0, more.find_last_of('\\')) : more);
        if (joined.size() > LineReader::kMaxLine)
          in.fail("statement continued with '\\' longer than " + std::to_string(LineReader::kMaxLine) + " bytes");
      }
      line = joined;
    }
    Tokenizer t(line);
    if (!t.next(tok)) continue;  // blank or comment
    if (tok == "v") {
      double xyz[3];
      int n = 0;
      while (t.next(tok)) {
        if (n < 3)
          xyz[n] = detail::parse_coordinate(tok, in);
        else
          require_number(tok, in);  // w, or the r g b of the vertex-colour extension
        ++n;
      }
      if (n < 3) in.fail("expected 3 coordinates, found " + std::to_string(n));
      if (n != 3 && n != 4 && n != 6)
        in.fail("expected x y z [w] or x y z r g b, found " + std::to_string(n) + " values");
      coords.insert(coords.end(), xyz, xyz + 3);
    } else if (tok == "f") {
      const std::int64_t defined = std::int64_t(coords.size() / 3);
      std::int64_t max_forward = 0;
      corners.clear();
      while (t.next(tok)) {
        std::int64_t v = parse_obj_corner(tok, in);
        if (v < 0) {  // relative to the last vertex defined so far
          if (v < -defined)  // (not -v > defined: -INT64_MIN overflows)
            in.fail("relative vertex index " + std::to_string(v) + " out of range (" +
                    std::to_string(defined) + " vertices defined before this line)");
          v = defined + v + 1;
        } else if (v > kMaxIndex) {
          in.fail("vertex index " + std::to_string(v) + " out of range [1, " +
                  std::to_string(kMaxIndex) + "]");
        } else if (v > defined) {
          max_forward = std::max(max_forward, v);
        }
        corners.push_back(int(v - 1));
      }
      if (corners.size() < 3) in.fail(too_few_corners(corners.size()));
      if (max_forward > 0) forward_refs.emplace_back(in.line(), max_forward);
      if (const std::int64_t r = repeated_corner(corners); r >= 0)
        in.fail(repeated_corner_message(r, 1));
      detail::append_fan(tris, corners.data(), corners.size());
    } else if (!is_ignored_obj_statement(tok)) {
      in.fail("unknown statement " + quote(tok));
    }
  }

  const std::int64_t nv = std::int64_t(coords.size() / 3);
  if (nv == 0) in.fail_binary("no vertices");
  for (const auto& [line_no, index] : forward_refs)
    if (index > nv)
      throw ParseError(path, line_no,
                       "vertex index " + std::to_string(index) + " out of range [1, " +
                           std::to_string(nv) + "]");
  return finish_mesh(in, coords, tris);
}

// ======================================================================================
// OFF
// ======================================================================================

namespace {

// Next line holding something other than blanks and comments, comment stripped.
bool next_content_line(LineReader& in, std::string_view& line) {
  while (in.next_line(line)) {
    line = strip_comment(line);
    if (!Tokenizer(line).at_end()) return true;
  }
  return false;
}

}  // namespace

TriMesh read_off(const std::string& path) {
  LineReader in(path);
  require_not_empty(in);

  std::string_view line, tok;
  if (!next_content_line(in, line)) in.fail_binary("no OFF header");
  Tokenizer header(line);
  header.next(tok);
  // [ST][C][N]OFF: texture coordinates, colours and normals follow each vertex's x y z and
  // are ignored. Plain OFF has exactly x y z per vertex. 4OFF/nOFF (other dimensions) and
  // the binary variant are not supported.
  std::string_view kw = tok;
  for (std::string_view prefix : {"ST", "C", "N"})
    if (kw.substr(0, prefix.size()) == prefix) kw.remove_prefix(prefix.size());
  // Some files (the Princeton Shape Benchmark's among them) run the vertex count into the
  // keyword: "OFF490 976 0".
  std::string_view glued;
  if (kw.size() > 3 && kw.substr(0, 3) == "OFF" &&
      kw.find_first_not_of("0123456789", 3) == std::string_view::npos) {
    glued = kw.substr(3);
    kw = kw.substr(0, 3);
  }
  // Plain OFF (no prefix) has exactly x y z per vertex, also as "OFF490 976 0".
  const bool plain = tok.substr(0, tok.size() - glued.size()) == "OFF";
  if (kw != "OFF") {
    if (tok.size() >= 3 && tok.substr(tok.size() - 3) == "OFF")
      in.fail("unsupported OFF variant " + quote(tok) + " (only [ST][C][N]OFF in 3D)");
    in.fail("not an OFF file: expected 'OFF', found " + quote(tok));
  }

  // The counts "V F [E]" follow the keyword, on its line or on the lines after it, in any
  // split ("V F E", "V\nF\nE"). A vertex line holds at least three numbers, so a line of
  // one number after "V F" is the edge count and anything else is the first vertex.
  static const char* const kCountNames[] = {"vertex count", "face count", "edge count"};
  std::uint64_t count[3] = {0, 0, 0};
  int counts = 0;
  auto take_counts = [&](Tokenizer t, std::string_view first) {
    std::string_view c = first;
    while (!c.empty() || t.next(c)) {
      if (counts == 0 && c == "BINARY") in.fail("unsupported OFF variant (binary)");
      if (counts == 3) in.fail("unexpected value after the edge count");
      count[counts] = parse_count(c, kCountNames[counts], in);
      ++counts;
      c = {};
    }
  };
  take_counts(header, glued);
  while (counts < 2) {
    if (!next_content_line(in, line))
      in.fail(counts == 0 ? "missing vertex and face counts"
                          : "expected vertex, face and edge counts");
    take_counts(Tokenizer(line), {});
  }
  // A content line read past the counts that belongs to the body (the first vertex).
  bool pending = false;
  if (counts == 2 && next_content_line(in, line)) {
    Tokenizer t(line);
    std::string_view a, b;
    if (t.next(a) && !t.next(b))
      take_counts(Tokenizer(line), {});
    else
      pending = true;
  }
  auto next_body_line = [&](std::string_view& l) {
    if (pending) return pending = false, true;  // `line` still holds it
    return next_content_line(in, l);
  };
  const std::uint64_t nv = count[0];
  const std::uint64_t nf = count[1];
  // A vertex count beyond the bytes left (a vertex line takes at least 6) is refused here,
  // not at the first face line read as a vertex ("expected 3 numbers ..., found 4" for plain
  // OFF). Smaller shortfalls get the line-by-line message ("file ends after ...").
  if (nv - (pending && nv > 0 ? 1 : 0) > in.bytes_left())
    in.fail("truncated: expected " + std::to_string(nv) + " vertices, the " +
            std::to_string(in.bytes_left()) + " bytes left in the file cannot hold them");

  std::vector<double> coords;
  coords.reserve(3 * detail::safe_reserve(nv, in.bytes_left()));
  for (std::uint64_t i = 0; i < nv; ++i) {
    if (!next_body_line(line)) in.fail(truncated(nv, "vertices", i));
    Tokenizer t(line);
    int n = 0;
    while (t.next(tok)) {
      if (n < 3)
        coords.push_back(detail::parse_coordinate(tok, in));
      else
        require_number(tok, in);
      ++n;
    }
    if (n < 3) in.fail("expected 3 coordinates, found " + std::to_string(n));
    if (plain && n > 3)
      in.fail("expected 3 numbers (x y z) on a vertex line of plain OFF, found " +
              std::to_string(n) + " (extra values need COFF, NOFF, STOFF...)");
  }
  // Only reached if the file really holds that many vertices.
  if (nv > std::uint64_t(kMaxIndex)) in.fail("too many vertices (" + std::to_string(nv) + ")");

  std::vector<int> tris;
  tris.reserve(3 * detail::safe_reserve(nf, in.bytes_left()));
  std::vector<int> corners;
  for (std::uint64_t f = 0; f < nf; ++f) {
    if (!next_body_line(line)) in.fail(truncated(nf, "faces", f));
    Tokenizer t(line);
    t.next(tok);
    const std::uint64_t n = parse_count(tok, "corner count", in);
    if (n < 3) in.fail(too_few_corners(n));
    corners.clear();
    for (std::uint64_t k = 0; k < n; ++k) {
      std::int64_t v;
      if (!t.next(tok))
        in.fail("expected " + std::to_string(n) + " vertex indices, found " + std::to_string(k));
      if (!detail::parse_int(tok, v)) in.fail("invalid vertex index " + quote(tok));
      if (!index_in_range(v, std::int64_t(nv))) in.fail(index_out_of_range(v, std::int64_t(nv)));
      corners.push_back(int(v));
    }
    while (t.next(tok)) require_number(tok, in);  // optional face colour
    if (const std::int64_t r = repeated_corner(corners); r >= 0)
      in.fail(repeated_corner_message(r, 0));
    detail::append_fan(tris, corners.data(), corners.size());
  }
  if (next_body_line(line)) in.fail("unexpected content after the last face");
  return finish_mesh(in, coords, tris);
}

// ======================================================================================
// PLY
// ======================================================================================

namespace {

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

bool parse_ply_type(std::string_view s, PlyType& t) {
  static const std::pair<std::string_view, PlyType> kNames[] = {
      {"char", PlyType::kInt8},      {"int8", PlyType::kInt8},       {"uchar", PlyType::kUint8},
      {"uint8", PlyType::kUint8},    {"short", PlyType::kInt16},     {"int16", PlyType::kInt16},
      {"ushort", PlyType::kUint16},  {"uint16", PlyType::kUint16},   {"int", PlyType::kInt32},
      {"int32", PlyType::kInt32},    {"uint", PlyType::kUint32},     {"uint32", PlyType::kUint32},
      {"float", PlyType::kFloat32},  {"float32", PlyType::kFloat32}, {"double", PlyType::kFloat64},
      {"float64", PlyType::kFloat64}};
  for (const auto& [name, type] : kNames)
    if (s == name) return t = type, true;
  return false;
}

std::size_t type_size(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 0;
}

bool is_integer(PlyType t) { return t != PlyType::kFloat32 && t != PlyType::kFloat64; }

// The canonical PLY name of a type, for messages.
const char* type_name(PlyType t) {
  switch (t) {
    case PlyType::kInt8: return "char";
    case PlyType::kUint8: return "uchar";
    case PlyType::kInt16: return "short";
    case PlyType::kUint16: return "ushort";
    case PlyType::kInt32: return "int";
    case PlyType::kUint32: return "uint";
    case PlyType::kFloat32: return "float";
    case PlyType::kFloat64: return "double";
  }
  return "?";
}

// The values an integer type holds: [lo, hi].
void integer_range(PlyType t, std::int64_t& lo, std::int64_t& hi) {
  switch (t) {
    case PlyType::kInt8: lo = INT8_MIN, hi = INT8_MAX; return;
    case PlyType::kUint8: lo = 0, hi = UINT8_MAX; return;
    case PlyType::kInt16: lo = INT16_MIN, hi = INT16_MAX; return;
    case PlyType::kUint16: lo = 0, hi = UINT16_MAX; return;
    case PlyType::kInt32: lo = INT32_MIN, hi = INT32_MAX; return;
    case PlyType::kUint32: lo = 0, hi = UINT32_MAX; return;
    default: lo = INT64_MIN, hi = INT64_MAX; return;
  }
}

// Little- or big-endian decoding of n bytes, independent of the host's byte order.
std::uint64_t load_bytes(const unsigned char* p, std::size_t n, bool big) {
  std::uint64_t v = 0;
  if (big)
    for (std::size_t i = 0; i < n; ++i) v = (v << 8) | p[i];
  else
    for (std::size_t i = n; i-- > 0;) v = (v << 8) | p[i];
  return v;
}

double decode_double(PlyType t, const unsigned char* p, bool big) {
  switch (t) {
    case PlyType::kInt8:
      return double(std::int8_t(p[0]));
    case PlyType::kUint8:
      return double(p[0]);
    case PlyType::kInt16:
      return double(std::int16_t(std::uint16_t(load_bytes(p, 2, big))));
    case PlyType::kUint16:
      return double(std::uint16_t(load_bytes(p, 2, big)));
    case PlyType::kInt32:
      return double(std::int32_t(std::uint32_t(load_bytes(p, 4, big))));
    case PlyType::kUint32:
      return double(std::uint32_t(load_bytes(p, 4, big)));
    case PlyType::kFloat32: {
      const std::uint32_t bits = std::uint32_t(load_bytes(p, 4, big));
      float f;
      std::memcpy(&f, &bits, 4);
      return double(f);
    }
    case PlyType::kFloat64: {
      const std::uint64_t bits = load_bytes(p, 8, big);
      double d;
      std::memcpy(&d, &bits, 8);
      return d;
    }
  }
  return 0;
}

// Only for integer types (checked when the header is read).
std::int64_t decode_int(PlyType t, const unsigned char* p, bool big) {
  switch (t) {
    case PlyType::kInt8:
      return std::int8_t(p[0]);
    case PlyType::kUint8:
      return p[0];
    case PlyType::kInt16:
      return std::int16_t(std::uint16_t(load_bytes(p, 2, big)));
    case PlyType::kUint16:
      return std::uint16_t(load_bytes(p, 2, big));
    case PlyType::kInt32:
      return std::int32_t(std::uint32_t(load_bytes(p, 4, big)));
    case PlyType::kUint32:
      return std::uint32_t(load_bytes(p, 4, big));
    default:
      return 0;
  }
}

// What a property is used for.
enum class Role { kSkip, kX, kY, kZ, kFaceIndices };

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // value type, or item type of a list
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
  Role role = Role::kSkip;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> props;
  // Smallest record size in binary (lists counted as empty); equals the record size when
  // there is no list.
  std::uint64_t min_record_size() const {
    std::uint64_t s = 0;
    for (const auto& p : props) s += type_size(p.is_list ? p.count_type : p.type);
    return s;
  }
  bool has_list() const {
    return std::any_of(props.begin(), props.end(), [](const PlyProperty& p) { return p.is_list; });
  }
};

enum class PlyFormat { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  int vertex_element = -1, face_element = -1;
};

std::string element_label(const PlyElement& e) {
  if (e.name == "vertex") return "vertices";
  if (e.name == "face") return "faces";
  return "'" + e.name + "' elements";
}

PlyHeader read_ply_header(LineReader& in) {
  std::string_view line, tok;
  if (!in.next_line(line)) in.fail_binary("file is empty");
  {
    Tokenizer t(line);
    if (!t.next(tok) || tok != "ply" || !t.at_end())
      in.fail("not a PLY file: expected 'ply', found " + quote(line));
  }
  PlyHeader h;
  bool have_format = false;
  for (;;) {
    if (!in.next_line(line)) in.fail("header ends without 'end_header'");
    Tokenizer t(line);
    if (!t.next(tok)) continue;
    if (tok == "comment" || tok == "obj_info") continue;
    if (tok == "end_header") {
      if (!t.at_end()) in.fail("unexpected text after 'end_header'");
      break;
    }
    if (tok == "format") {
      std::string_view fmt, version;
      if (!t.next(fmt) || !t.next(version) || !t.at_end())
        in.fail("expected 'format <ascii|binary_little_endian|binary_big_endian> 1.0'");
      if (fmt == "ascii")
        h.format = PlyFormat::kAscii;
      else if (fmt == "binary_little_endian")
        h.format = PlyFormat::kBinaryLittleEndian;
      else if (fmt == "binary_big_endian")
        h.format = PlyFormat::kBinaryBigEndian;
      else
        in.fail("unknown format " + quote(fmt));
      if (version != "1.0") in.fail("unsupported PLY version " + quote(version));
      have_format = true;
    } else if (tok == "element") {
      if (!have_format) in.fail("'element' before 'format'");
      PlyElement e;
      std::string_view name, count;
      if (!t.next(name) || !t.next(count) || !t.at_end())
        in.fail("expected 'element <name> <count>'");
      e.name = std::string(name);
      e.count = parse_count(count, "element count", in);
      // Only the two elements that are read must be unique (no quadratic scan over the rest).
      int* slot = e.name == "vertex" ? &h.vertex_element
                  : e.name == "face" ? &h.face_element
                                     : nullptr;
      if (slot) {
        if (*slot >= 0) in.fail("duplicate element " + quote(name));
        *slot = int(h.elements.size());
      }
      h.elements.push_back(std::move(e));
    } else if (tok == "property") {
      if (h.elements.empty()) in.fail("'property' before any 'element'");
      PlyElement& e = h.elements.back();
      PlyProperty p;
      std::string_view type, name;
      if (!t.next(type)) in.fail("expected a property type");
      if (type == "list") {
        std::string_view ctype;
        if (!t.next(ctype) || !t.next(type))
          in.fail("expected 'property list <count type> <item type> <name>'");
        if (!parse_ply_type(ctype, p.count_type)) in.fail("unknown property type " + quote(ctype));
        if (!is_integer(p.count_type))
          in.fail("list count type " + quote(ctype) + " is not an integer type");
        p.is_list = true;
      }
      if (!parse_ply_type(type, p.type)) in.fail("unknown property type " + quote(type));
      if (!t.next(name) || !t.at_end()) in.fail("expected 'property <type> <name>'");
      p.name = std::string(name);
      if (e.name == "vertex" && !p.is_list) {
        if (p.name == "x") p.role = Role::kX;
        if (p.name == "y") p.role = Role::kY;
        if (p.name == "z") p.role = Role::kZ;
      }
      if (e.name == "face" && (p.name == "vertex_indices" || p.name == "vertex_index")) {
        if (!p.is_list) in.fail("face property " + quote(name) + " must be a list");
        if (!is_integer(p.type))
          in.fail("face property " + quote(name) + " must have an integer type");
        p.role = Role::kFaceIndices;
      }
      if (p.role != Role::kSkip &&
          std::any_of(e.props.begin(), e.props.end(),
                      [&](const PlyProperty& o) { return o.role == p.role; }))
        in.fail("duplicate property " + quote(name) + " in element " + e.name);
      e.props.push_back(std::move(p));
    } else {
      in.fail("unknown header keyword " + quote(tok));
    }
  }

  if (!have_format) in.fail("header has no 'format' line");
  for (const auto& e : h.elements)
    if (e.props.empty() && e.count > 0) in.fail("element " + quote(e.name) + " has no properties");
  if (h.vertex_element < 0) in.fail("header has no 'element vertex'");
  if (h.face_element < 0) in.fail("header has no 'element face' (point clouds are not supported)");
  const PlyElement& ve = h.elements[std::size_t(h.vertex_element)];
  for (const char* axis : {"x", "y", "z"})
    if (std::none_of(ve.props.begin(), ve.props.end(),
                     [&](const PlyProperty& p) { return p.name == axis && !p.is_list; }))
      in.fail(std::string("element vertex has no scalar property '") + axis + "'");
  const PlyElement& fe = h.elements[std::size_t(h.face_element)];
  if (std::none_of(fe.props.begin(), fe.props.end(),
                   [](const PlyProperty& p) { return p.role == Role::kFaceIndices; }))
    in.fail("element face has no list property 'vertex_indices' or 'vertex_index'");
  if (ve.count == 0) in.fail("no vertices");
  if (fe.count == 0) in.fail("no faces");
  return h;
}

// Reads the elements of a PLY body, in header order, into coords/tris. Elements other than
// vertex and face, and properties other than x, y, z and the face index list, are skipped.
class PlyBodyReader {
 public:
  PlyBodyReader(LineReader& in, const PlyHeader& h)
      : in_(in), h_(h), big_(h.format == PlyFormat::kBinaryBigEndian) {
    num_vertices_ = std::int64_t(h.elements[std::size_t(h.vertex_element)].count);
  }

  void read(std::vector<double>& coords, std::vector<int>& tris) {
    for (std::size_t ei = 0; ei < h_.elements.size(); ++ei) {
      const PlyElement& e = h_.elements[ei];
      const bool is_vertex = int(ei) == h_.vertex_element;
      const bool is_face = int(ei) == h_.face_element;
      const bool binary = h_.format != PlyFormat::kAscii;
      if (e.count == 0) continue;
      std::size_t capacity;
      if (binary) {
        // Every record takes at least min_record_size bytes: check the count against the
        // file size before reserving anything.
        const std::uint64_t min_size = e.min_record_size();
        const std::uint64_t fits = in_.bytes_left() / min_size;
        if (e.count > fits)
          in_.fail_binary(e.has_list()
                              ? "truncated: expected " + std::to_string(e.count) + " " +
                                    element_label(e) + ", the " + std::to_string(in_.bytes_left()) +
                                    " bytes left hold at most " + std::to_string(fits)
                              : truncated(e.count, element_label(e), fits));
        capacity = std::size_t(e.count);
      } else {
        capacity = detail::safe_reserve(e.count, in_.bytes_left());
      }
      // Checked only once the file size backs the count (binary) or the vertices were read
      // (ASCII), so that a lying header is reported as truncation.
      if (is_vertex && binary) check_vertex_count(e.count);
      if (is_vertex) coords.reserve(3 * capacity);
      if (is_face) tris.reserve(3 * capacity);
      for (std::uint64_t r = 0; r < e.count; ++r) {
        if (binary)
          read_binary_record(e, r, is_vertex, coords, tris);
        else
          read_ascii_record(e, r, is_vertex, coords, tris);
      }
      if (is_vertex && !binary) check_vertex_count(e.count);
    }
  }

 private:
  void check_vertex_count(std::uint64_t n) const {
    if (n > std::uint64_t(kMaxIndex)) in_.fail("too many vertices (" + std::to_string(n) + ")");
  }

  // ---- binary ----
  void read_exact(void* dst, std::size_t n, const PlyElement& e, std::uint64_t r) {
    if (in_.read_bytes(dst, n) != n) in_.fail_binary(truncated(e.count, element_label(e), r));
  }

  void read_binary_record(const PlyElement& e, std::uint64_t r, bool is_vertex,
                          std::vector<double>& coords, std::vector<int>& tris) {
    const std::uint64_t start = in_.offset();
    unsigned char b[8];
    double xyz[3] = {0, 0, 0};
    for (const PlyProperty& p : e.props) {
      if (!p.is_list) {
        read_exact(b, type_size(p.type), e, r);
        if (p.role == Role::kSkip) continue;
        const double v = decode_double(p.type, b, big_);
        if (!std::isfinite(v))
          in_.fail_binary(record_name(e, r, start) + ": coordinate " + p.name + " is not finite (" +
                          (std::isnan(v) ? "nan"
                           : v > 0       ? "inf"
                                         : "-inf") +
                          ")");
        xyz[int(p.role) - int(Role::kX)] = v;
        continue;
      }
      read_exact(b, type_size(p.count_type), e, r);
      const std::int64_t n = decode_int(p.count_type, b, big_);
      if (n < 0)
        in_.fail_binary(record_name(e, r, start) + ": negative list count " + std::to_string(n));
      const std::size_t item = type_size(p.type);
      if (std::uint64_t(n) > in_.bytes_left() / item)
        in_.fail_binary("truncated: " + record_name(e, r, start) + " has a list of " +
                        std::to_string(n) + " items, the file ends first");
      if (p.role != Role::kFaceIndices) {
        in_.skip_bytes(std::uint64_t(n) * item);
        continue;
      }
      if (n < 3) in_.fail_binary(record_name(e, r, start) + ": " + too_few_corners(std::size_t(n)));
      corners_.clear();
      for (std::int64_t k = 0; k < n; ++k) {
        read_exact(b, item, e, r);
        const std::int64_t v = decode_int(p.type, b, big_);
        if (!index_in_range(v, num_vertices_))
          in_.fail_binary(record_name(e, r, start) + ": " + index_out_of_range(v, num_vertices_));
        corners_.push_back(int(v));
      }
      if (const std::int64_t rep = repeated_corner(corners_); rep >= 0)
        in_.fail_binary(record_name(e, r, start) + ": " + repeated_corner_message(rep, 0));
      detail::append_fan(tris, corners_.data(), corners_.size());
    }
    if (is_vertex) coords.insert(coords.end(), xyz, xyz + 3);
  }

  // "vertex 12 (byte offset 345)": names a binary record by its index and first byte.
  static std::string record_name(const PlyElement& e, std::uint64_t r, std::uint64_t start) {
    return e.name + " " + std::to_string(r) + " (byte offset " + std::to_string(start) + ")";
  }

  // ---- ASCII: one record per line ----
  void read_ascii_record(const PlyElement& e, std::uint64_t r, bool is_vertex,
                         std::vector<double>& coords, std::vector<int>& tris) {
    std::string_view line, tok;
    do {
      if (!in_.next_line(line)) in_.fail(truncated(e.count, element_label(e), r));
    } while (Tokenizer(line).at_end());
    Tokenizer t(line);
    auto next = [&](const PlyProperty& p) {
      if (!t.next(tok))
        in_.fail("expected a value for property " + quote(p.name) + " of " + e.name);
      return tok;
    };
    auto next_int = [&](const PlyProperty& p) {
      std::int64_t v;
      if (!detail::parse_int(next(p), v)) in_.fail("expected an integer, found " + quote(tok));
      return v;
    };
    // A value of integer type `type` must be a decimal integer within the type's range (as
    // in binary, where the type fixes what a value can be): "1.5" or "300" for a uchar are
    // errors, not 1.5 and 300. `what` is "", " list count" or " list item".
    // check_range: the same for a value already parsed as an integer (x, from the text v).
    auto check_range = [&](const PlyProperty& p, PlyType type, bool parsed, std::int64_t x,
                           std::string_view v, const char* what) {
      std::int64_t lo, hi;
      integer_range(type, lo, hi);
      if (!parsed || x < lo || x > hi)
        in_.fail("property " + quote(p.name) + what + " of " + e.name + " has type " +
                 type_name(type) + ": expected an integer in [" + std::to_string(lo) + ", " +
                 std::to_string(hi) + "], found " + quote(v));
    };
    auto check_integer = [&](const PlyProperty& p, PlyType type, std::string_view v,
                             const char* what) {
      std::int64_t x = 0;
      const bool parsed = detail::parse_int(v, x);  // before x is read below
      check_range(p, type, parsed, x, v, what);
      return x;
    };
    double xyz[3] = {0, 0, 0};
    for (const PlyProperty& p : e.props) {
      if (!p.is_list) {
        const std::string_view v = next(p);
        if (is_integer(p.type)) {
          const std::int64_t x = check_integer(p, p.type, v, "");
          if (p.role != Role::kSkip) xyz[int(p.role) - int(Role::kX)] = double(x);
        } else if (p.role == Role::kSkip) {
          require_number(v, in_);
        } else {
          xyz[int(p.role) - int(Role::kX)] = detail::parse_coordinate(v, in_);
        }
        continue;
      }
      const std::int64_t n = next_int(p);
      if (n < 0) in_.fail("negative list count " + std::to_string(n));
      check_range(p, p.count_type, true, n, tok, " (list count)");
      if (p.role != Role::kFaceIndices) {
        for (std::int64_t k = 0; k < n; ++k) {
          const std::string_view v = next(p);
          if (is_integer(p.type))
            check_integer(p, p.type, v, " (list item)");
          else
            require_number(v, in_);
        }
        continue;
      }
      if (n < 3) in_.fail(too_few_corners(std::size_t(n)));
      corners_.clear();
      for (std::int64_t k = 0; k < n; ++k) {
        const std::int64_t v = next_int(p);
        if (!index_in_range(v, num_vertices_)) in_.fail(index_out_of_range(v, num_vertices_));
        check_range(p, p.type, true, v, tok, " (list item)");
        corners_.push_back(int(v));
      }
      if (const std::int64_t rep = repeated_corner(corners_); rep >= 0)
        in_.fail(repeated_corner_message(rep, 0));
      detail::append_fan(tris, corners_.data(), corners_.size());
    }
    if (!t.at_end()) {
      t.next(tok);
      in_.fail("unexpected value " + quote(tok) + " after the last property of " + e.name);
    }
    if (is_vertex) coords.insert(coords.end(), xyz, xyz + 3);
  }

  LineReader& in_;
  const PlyHeader& h_;
  const bool big_;  // binary_big_endian
  std::int64_t num_vertices_ = 0;
  std::vector<int> corners_;
};

}  // namespace

TriMesh read_ply(const std::string& path) {
  LineReader in(path);
  const PlyHeader h = read_ply_header(in);
  std::vector<double> coords;
  std::vector<int> tris;
  PlyBodyReader(in, h).read(coords, tris);
  if (h.format == PlyFormat::kAscii) {
    std::string_view line;
    while (in.next_line(line))
      if (!Tokenizer(line).at_end()) in.fail("unexpected content after the last element");
  } else {
    // Binary data ends with the last element. Trailing blanks (a newline some writers add)
    // are accepted; any other byte means the header's counts miss part of the file (its
    // faces read as far as the counts say would be a silently smaller mesh).
    const std::uint64_t extra = in.bytes_left();
    char buf[4096];
    std::size_t n;
    while ((n = in.read_bytes(buf, sizeof buf)) > 0)
      for (std::size_t k = 0; k < n; ++k)
        if (!Tokenizer::is_blank(buf[k]) && buf[k] != '\n')
          in.fail_binary("unexpected " + std::to_string(extra) +
                         " bytes after the last element (counts in the header too small?)");
  }
  return finish_mesh(in, coords, tris);
}

// ======================================================================================
// Dispatch
// ======================================================================================

namespace {
std::string lower_extension(const std::string& path) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return char(std::tolower(c)); });
  return ext;
}
}  // namespace

TriMesh read_mesh(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".obj") return read_obj(path);
  if (ext == ".ply") return read_ply(path);
  if (ext == ".off") return read_off(path);
  throw ParseError(path, 0, "unknown mesh format " + quote(ext) + " (expected .obj, .ply or .off)");
}

// ======================================================================================
// Writers
// ======================================================================================

namespace {

// Buffered output to PATH.tmp; commit() closes and renames it over PATH. If commit() is
// never reached the temporary file is removed.
class AtomicFileWriter {
 public:
  explicit AtomicFileWriter(const std::string& path) : path_(path), tmp_(path + ".tmp") {
    file_ = std::fopen(tmp_.c_str(), "wb");
    if (!file_)
      throw IoError(path_, std::string("cannot open for writing: ") + std::strerror(errno));
    buf_.reserve(kFlushAt + 4096);
  }
  ~AtomicFileWriter() {
    if (file_) {
      std::fclose(file_);
      std::remove(tmp_.c_str());
    }
  }
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

  void put(std::string_view s) {
    buf_.append(s);
    if (buf_.size() >= kFlushAt) flush();
  }
  void put(char c) { buf_.push_back(c); }
  // %.17g: enough digits for an exact round trip of every double.
  void put_double(double v) {
    char tmp[32];
    auto r = std::to_chars(tmp, tmp + sizeof tmp, v, std::chars_format::general, 17);
    buf_.append(tmp, r.ptr);
  }
  void put_int(std::int64_t v) {
    char tmp[24];
    auto r = std::to_chars(tmp, tmp + sizeof tmp, v);
    buf_.append(tmp, r.ptr);
  }
  // Little-endian binary values.
  void put_le(std::uint64_t bits, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) buf_.push_back(char((bits >> (8 * i)) & 0xff));
  }
  void put_f64(double v) {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    put_le(bits, 8);
  }
  void end_record() {
    if (buf_.size() >= kFlushAt) flush();
  }

  void commit() {
    flush();
    const bool ok = std::fflush(file_) == 0 && !std::ferror(file_);
    const int close_rc = std::fclose(file_);
    file_ = nullptr;
    if (!ok || close_rc != 0) {
      const int err = errno;
      std::remove(tmp_.c_str());
      throw IoError(path_, std::string("write error: ") + std::strerror(err));
    }
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0) {
      const int err = errno;
      std::remove(tmp_.c_str());
      throw IoError(path_, std::string("cannot rename ") + tmp_ + ": " + std::strerror(err));
    }
  }

 private:
  static constexpr std::size_t kFlushAt = std::size_t(1) << 20;
  void flush() {
    if (!buf_.empty() && std::fwrite(buf_.data(), 1, buf_.size(), file_) != buf_.size())
      throw IoError(path_, std::string("write error: ") + std::strerror(errno));
    buf_.clear();
  }

  std::string path_, tmp_;
  std::FILE* file_ = nullptr;
  std::string buf_;
};

}  // namespace

void write_obj(const std::string& path, const Vertices& V, const Faces& F) {
  validate_mesh(V, F, path);
  AtomicFileWriter w(path);
  w.put("# ");
  w.put_int(V.rows());
  w.put(" vertices, ");
  w.put_int(F.rows());
  w.put(" faces\n");
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    w.put("v");
    for (int k = 0; k < 3; ++k) w.put(' '), w.put_double(V(i, k));
    w.put('\n');
    w.end_record();
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    w.put("f");
    for (int k = 0; k < 3; ++k) w.put(' '), w.put_int(std::int64_t(F(f, k)) + 1);
    w.put('\n');
    w.end_record();
  }
  w.commit();
}

void write_off(const std::string& path, const Vertices& V, const Faces& F) {
  validate_mesh(V, F, path);
  AtomicFileWriter w(path);
  w.put("OFF\n");
  w.put_int(V.rows());
  w.put(' ');
  w.put_int(F.rows());
  w.put(" 0\n");
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (k) w.put(' ');
      w.put_double(V(i, k));
    }
    w.put('\n');
    w.end_record();
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    w.put("3");
    for (int k = 0; k < 3; ++k) w.put(' '), w.put_int(F(f, k));
    w.put('\n');
    w.end_record();
  }
  w.commit();
}

namespace {
void write_ply_impl(const std::string& path, const Vertices& V, const Faces& F,
                    const std::vector<std::array<unsigned char, 3>>& vertex_colors,
                    const std::vector<std::array<unsigned char, 3>>& face_colors, bool ascii) {
  validate_mesh(V, F, path);
  const bool colored = !face_colors.empty();
  const bool vcolored = !vertex_colors.empty();
  if (colored && face_colors.size() != std::size_t(F.rows()))
    throw InvalidArgument(path + ": " + std::to_string(face_colors.size()) + " face colours for " +
                          std::to_string(F.rows()) + " faces");
  if (vcolored && vertex_colors.size() != std::size_t(V.rows()))
    throw InvalidArgument(path + ": " + std::to_string(vertex_colors.size()) +
                          " vertex colours for " + std::to_string(V.rows()) + " vertices");
  AtomicFileWriter w(path);
  w.put("ply\nformat ");
  w.put(ascii ? "ascii" : "binary_little_endian");
  w.put(" 1.0\ncomment written by lcollision\nelement vertex ");
  w.put_int(V.rows());
  w.put("\nproperty double x\nproperty double y\nproperty double z\n");
  if (vcolored) w.put("property uchar red\nproperty uchar green\nproperty uchar blue\n");
  w.put("element face ");
  w.put_int(F.rows());
  w.put("\nproperty list uchar int vertex_indices\n");
  if (colored) w.put("property uchar red\nproperty uchar green\nproperty uchar blue\n");
  w.put("end_header\n");
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    for (int k = 0; k < 3; ++k) {
      if (!ascii) {
        w.put_f64(V(i, k));
        continue;
      }
      if (k) w.put(' ');
      w.put_double(V(i, k));
    }
    if (vcolored)
      for (unsigned char c : vertex_colors[std::size_t(i)]) {
        if (ascii) w.put(' '), w.put_int(c);
        else w.put_le(c, 1);
      }
    if (ascii) w.put('\n');
    w.end_record();
  }
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    if (ascii) {
      w.put("3");
      for (int k = 0; k < 3; ++k) w.put(' '), w.put_int(F(f, k));
      if (colored)
        for (unsigned char c : face_colors[std::size_t(f)]) w.put(' '), w.put_int(c);
      w.put('\n');
    } else {
      w.put_le(3, 1);
      for (int k = 0; k < 3; ++k) w.put_le(std::uint32_t(F(f, k)), 4);
      if (colored)
        for (unsigned char c : face_colors[std::size_t(f)]) w.put_le(c, 1);
    }
    w.end_record();
  }
  w.commit();
}

}  // namespace

void write_ply(const std::string& path, const Vertices& V, const Faces& F,
               const std::vector<std::array<unsigned char, 3>>& face_colors, bool ascii) {
  write_ply_impl(path, V, F, {}, face_colors, ascii);
}

void write_ply_vertex_colours(const std::string& path, const Vertices& V, const Faces& F,
                              const std::vector<std::array<unsigned char, 3>>& vertex_colors,
                              bool ascii) {
  write_ply_impl(path, V, F, vertex_colors, {}, ascii);
}

void write_mesh(const std::string& path, const Vertices& V, const Faces& F) {
  const std::string ext = lower_extension(path);
  if (ext == ".obj") return write_obj(path, V, F);
  if (ext == ".ply") return write_ply(path, V, F);
  if (ext == ".off") return write_off(path, V, F);
  throw InvalidArgument(path + ": unknown mesh format " + quote(ext) +
                        " (expected .obj, .ply or .off)");
}

// ======================================================================================
// validate_mesh
// ======================================================================================

void validate_mesh(const Vertices& V, const Faces& F, const std::string& what) {
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(V(i, k))) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "%g", V(i, k));
        throw InvalidArgument(what + ": vertex " + std::to_string(i) +
                              " has a non-finite coordinate (" + buf + ")");
      }
  const Eigen::Index nv = V.rows();
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) < 0 || F(f, k) >= nv)
        throw InvalidArgument(what + ": face " + std::to_string(f) + " has vertex index " +
                              std::to_string(F(f, k)) + " outside [0, " + std::to_string(nv) + ")");
  // Distinct corners (the readers reject such faces too; the detector's vertex-sharing
  // tests assume them).
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (F(f, 0) == F(f, 1) || F(f, 1) == F(f, 2) || F(f, 0) == F(f, 2))
      throw InvalidArgument(what + ": face " + std::to_string(f) + " repeats vertex index " +
                            std::to_string(F(f, 1) == F(f, 2) ? F(f, 1) : F(f, 0)));
}

}  // namespace lcol
