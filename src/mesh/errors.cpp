#include "mesh/errors.h"

namespace lcol {

static std::string format_parse_error(const std::string& file, std::int64_t line,
                                      const std::string& detail) {
  if (line > 0) return file + ":" + std::to_string(line) + ": " + detail;
  return file + ": " + detail;
}

ParseError::ParseError(std::string file, std::int64_t line, std::string detail)
    : Error(format_parse_error(file, line, detail)),
      file_(std::move(file)),
      line_(line),
      detail_(std::move(detail)) {}

}  // namespace lcol
