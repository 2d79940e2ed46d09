// JSON files read with errors that name the file and the line (the manifests, model.json,
// the MakeHuman skeleton and weights, the report's run files).
//
// read_json_file(path): the parsed document; IoError when PATH cannot be read, ParseError
// "PATH:LINE: malformed JSON: WHAT" when it is not JSON (LINE: 1-based line of the byte where
// parsing stopped; WHAT: nlohmann's reason without its "[json.exception...]" tag).
// parse_json_text(text, path): the same for text already read from PATH.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace lcol {

nlohmann::json parse_json_text(const std::string& text, const std::string& path);
nlohmann::json read_json_file(const std::string& path);

}  // namespace lcol
