// Output helpers of the geometry commands: JSON text that never throws on user-provided
// strings, and output folders created with a typed error.
//
// Conventions: file names come from the file system and need not be valid UTF-8; JSON text
// written by the commands replaces every invalid byte by U+FFFD (the replacement character)
// instead of throwing (nlohmann::json's default). An output folder that cannot be created
// throws IoError naming the folder and the reason ("a file of that name exists", or the
// system's message), never the raw std::filesystem text.
#pragma once
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include "mesh/input_file.h"
#include "mesh/output_lock.h"
#include "mesh/errors.h"

namespace lcol::cli {

// j.dump(indent) with invalid UTF-8 in strings replaced by U+FFFD (never throws type_error 316).
template <class Json>
std::string json_text(const Json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

// 100 v with `digits` decimals and a '%' ("12.34%"), or "n/a" when v is not finite (a rate of
// an absent class, an accuracy of no sample): what the text output prints where JSON has null.
inline std::string percent_text(double v, int digits = 2) {
  if (!std::isfinite(v)) return "n/a";
  char b[48];
  std::snprintf(b, sizeof b, "%.*f%%", digits, 100 * v);
  return b;
}

// `s` with every byte that is not part of a valid UTF-8 sequence (overlong forms, surrogates
// and code points above U+10FFFF included) replaced by `with`.
inline std::string replace_invalid_utf8(const std::string& s, char with) {
  std::string out;
  out.reserve(s.size());
  const auto* b = reinterpret_cast<const unsigned char*>(s.data());
  const size_t n = s.size();
  for (size_t i = 0; i < n;) {
    const unsigned c = b[i];
    size_t len = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    bool ok = len > 0 && i + len <= n;
    unsigned cp = len == 1 ? c : len == 2 ? c & 0x1f : len == 3 ? c & 0x0f : c & 0x07;
    for (size_t k = 1; ok && k < len; ++k) {
      ok = (b[i + k] & 0xc0) == 0x80;
      cp = (cp << 6) | (b[i + k] & 0x3f);
    }
    if (ok) {
      static const unsigned lowest[5] = {0, 0, 0x80, 0x800, 0x10000};
      ok = cp >= lowest[len] && cp <= 0x10ffff && !(cp >= 0xd800 && cp <= 0xdfff);
    }
    if (ok) {
      out.append(s, i, len);
      i += len;
    } else {
      out.push_back(with);
      ++i;
    }
  }
  return out;
}

// Makes the names unique in place: a name seen before gets "_2", "_3", ... (the first free).
inline void number_repeats(std::vector<std::string>& names) {
  std::set<std::string> taken;
  for (std::string& s : names) {
    if (taken.insert(s).second) continue;
    std::string numbered;
    for (int k = 2; taken.count(numbered = s + "_" + std::to_string(k)); ++k) {
    }
    taken.insert(numbered);
    s = numbered;
  }
}

// A name per input file, for the outputs of a run over several files: "STEM" when no other
// input has that stem; otherwise "NAME" (x.obj beside x.ply); if names still clash (a/x.obj
// and b/x.obj), "PARENT_NAME" (a_x.obj); each + `suffix`. Decided before anything is written.
// Names that still clash (one file given twice, or p/x.obj in two folders both named p):
// with `number_clashes`, the later ones get "_2", "_3", ... (before the suffix); else
// InvalidArgument "OPTION: 'A' and 'B' would both be written to NAME; ADVICE".
inline std::vector<std::string> file_labels(const std::vector<std::string>& files, const std::string& suffix,
                                            const std::string& option, const std::string& advice,
                                            bool number_clashes = false) {
  namespace fs = std::filesystem;
  const size_t n = files.size();
  auto clashes = [&](auto&& name_of) {
    std::map<std::string, int> count;
    for (size_t i = 0; i < n; ++i) ++count[name_of(i)];
    std::vector<bool> c(n);
    for (size_t i = 0; i < n; ++i) c[i] = count[name_of(i)] > 1;
    return c;
  };
  auto stem = [&](size_t i) { return fs::path(files[i]).stem().string(); };
  auto name = [&](size_t i) { return fs::path(files[i]).filename().string(); };
  auto parent = [&](size_t i) {  // the folder's name, also for a relative path ("x.obj", "../x.obj")
    std::error_code ec;
    const fs::path abs = fs::absolute(files[i], ec);
    const fs::path p = (ec ? fs::path(files[i]) : abs.lexically_normal()).parent_path().filename();
    return (p.empty() || p == "." || p == ".." ? "" : p.string() + "_") + name(i);
  };
  const std::vector<bool> by_stem = clashes(stem), by_name = clashes(name);
  std::vector<std::string> names(n);
  for (size_t i = 0; i < n; ++i) names[i] = !by_stem[i] ? stem(i) : !by_name[i] ? name(i) : parent(i);
  if (number_clashes) {
    number_repeats(names);
  } else {
    std::map<std::string, size_t> first;
    for (size_t i = 0; i < n; ++i) {
      auto [it, fresh] = first.emplace(names[i], i);
      if (!fresh)
        throw InvalidArgument(option + ": '" + files[it->second] + "' and '" + files[i] + "' would both be written to " +
                              names[i] + suffix + "; " + advice);
    }
  }
  for (std::string& s : names) s += suffix;
  return names;
}

// The lock of a file output (mesh/output_lock.h), its folder created first when missing: held
// by the caller for the run, so that a second run writing the same file is refused.
inline OutputLock lock_output_file(const std::string& path);

// Creates `dir` and its parents if missing. Throws IoError, what() "DIR: cannot create the
// output folder[ for WHAT]: REASON", when it cannot (a file of that name exists, a parent is a
// file, no permission, ...). `what` names the option for the message (e.g. "--colour").
inline void make_output_folder(const std::string& dir, const std::string& what = "") {
  namespace fs = std::filesystem;
  std::error_code ec;
  const std::string label =
      "cannot create the output folder" + (what.empty() ? "" : " for " + what);
  if (fs::is_directory(dir, ec)) return;
  ec.clear();
  if (fs::exists(fs::symlink_status(dir, ec)))
    throw IoError(dir, label + ": a file of that name exists");
  // The nearest existing ancestor must be a folder too.
  for (fs::path p = fs::path(dir).parent_path(); !p.empty(); p = p.parent_path()) {
    std::error_code e2;
    const fs::file_status st = fs::status(p, e2);
    if (fs::exists(st)) {
      if (!fs::is_directory(st))
        throw IoError(dir, label + ": '" + p.string() + "' is a file, not a folder");
      break;
    }
    if (p == p.parent_path()) break;
  }
  ec.clear();
  fs::create_directories(dir, ec);
  if (ec) throw IoError(dir, label + ": " + ec.message());
  if (!fs::is_directory(dir, ec)) throw IoError(dir, label + ": it is not a folder");
}

inline OutputLock lock_output_file(const std::string& path) {
  const std::filesystem::path p(path);
  if (p.has_parent_path()) make_output_folder(p.parent_path().string(), "--out");
  return OutputLock(path);
}

// An output file that the command (re)writes when it finishes, checked before any work:
// refuses a folder of that name, a path that is also one of `inputs` (the same file, however
// named; empty entries are skipped), and an existing file that does not start with `magic`
// (the first bytes of the kind written, e.g. "PK" for a libtorch archive; empty: any file),
// so that `--out` never replaces the user's data or another kind of file.
inline void check_output_file(const std::string& out, const std::string& option,
                              const std::vector<std::string>& inputs, const std::string& magic,
                              const std::string& kind) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(out, ec)) throw IoError(out, option + " names a folder; give " + kind + " path");
  for (const std::string& in : inputs) {
    std::error_code e2;
    if (!in.empty() && fs::exists(in, e2) && fs::equivalent(out, in, e2))
      throw InvalidArgument(out + ": " + option + " is also an input of this command; choose another " + option);
  }
  if (!magic.empty() && fs::is_regular_file(out, ec)) {
    std::string head(magic.size(), '\0');
    if (InputFile(out).read(head.data(), head.size()) != head.size() || head != magic)
      throw InvalidArgument(out + ": exists and is not " + kind + "; remove it or choose another " + option);
  }
}

// The magic bytes of the files the commands write.
constexpr const char* kTorchMagic = "PK";  // libtorch archives are zip files
inline const std::string kHdf5Magic = std::string("\x89HDF\r\n\x1a\n", 8);

// A file the command writes as PLY must be named so: throws InvalidArgument "OPTION writes
// PLY: give a .ply file name (got 'PATH')" otherwise (the extension case-insensitive), so
// that out.obj never silently holds PLY bytes.
inline void require_ply_name(const std::string& path, const std::string& option) {
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& ch : ext) ch = char(std::tolower(static_cast<unsigned char>(ch)));
  if (ext != ".ply")
    throw InvalidArgument(option + " writes PLY: give a .ply file name (got '" + path + "')");
}

}  // namespace lcol::cli
