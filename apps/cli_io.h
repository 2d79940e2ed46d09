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
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "mesh/errors.h"

namespace lcol::cli {

// j.dump(indent) with invalid UTF-8 in strings replaced by U+FFFD (never throws type_error 316).
template <class Json>
std::string json_text(const Json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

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
