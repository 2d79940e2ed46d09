#include "body/util.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "mesh/errors.h"

namespace lcol::detail {

std::string read_text_file(const std::string& path) {
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw IoError(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (fstat(fileno(f), &st) != 0 || !S_ISREG(st.st_mode)) {
    std::fclose(f);
    throw IoError(path, "not a regular file");
  }
  std::string text(size_t(st.st_size), '\0');
  const size_t n = text.empty() ? 0 : std::fread(&text[0], 1, text.size(), f);
  const bool err = std::ferror(f) != 0;
  std::fclose(f);
  if (err || n != text.size()) throw IoError(path, "read error");
  return text;
}

}  // namespace lcol::detail
