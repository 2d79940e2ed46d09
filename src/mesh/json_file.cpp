#include "mesh/json_file.h"

#include <algorithm>

#include "mesh/errors.h"
#include "mesh/input_file.h"

namespace lcol {

nlohmann::json parse_json_text(const std::string& text, const std::string& path) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte: 1-based position of the byte where parsing stopped (past the end at EOF).
    const size_t at = std::min<size_t>(e.byte > 0 ? e.byte - 1 : 0, text.size());
    const long long line = 1 + std::count(text.begin(), text.begin() + std::ptrdiff_t(at), '\n');
    std::string what = e.what();
    // "[json.exception.parse_error.101] parse error at line 3, column 1: syntax error ..."
    const size_t colon = what.rfind(": ");
    if (colon != std::string::npos) what = what.substr(colon + 2);
    throw ParseError(path, line, "malformed JSON: " + what);
  } catch (const nlohmann::json::out_of_range& e) {
    // A number beyond double (1e400): nlohmann gives no position.
    std::string what = e.what();
    const size_t close = what.find("] ");
    if (close != std::string::npos) what = what.substr(close + 2);
    throw ParseError(path, 0, "malformed JSON: " + what);
  }
}

nlohmann::json read_json_file(const std::string& path) {
  return parse_json_text(read_input_file(path, "a JSON file"), path);
}

}  // namespace lcol
