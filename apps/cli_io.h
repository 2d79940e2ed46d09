// Output helpers of the geometry commands: JSON text that never throws on user-provided
// strings.
//
// Conventions: file names come from the file system and need not be valid UTF-8; JSON text
// written by the commands replaces every invalid byte by U+FFFD (the replacement character)
// instead of throwing (nlohmann::json's default).
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace lcol::cli {

// j.dump(indent) with invalid UTF-8 in strings replaced by U+FFFD (never throws type_error 316).
template <class Json>
std::string json_text(const Json& j, int indent = -1) {
  return j.dump(indent, ' ', false, nlohmann::json::error_handler_t::replace);
}

}  // namespace lcol::cli
