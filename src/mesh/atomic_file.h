// Writing a whole file atomically: readers see the old file or the new one, never a part.
#pragma once
#include <string>

namespace lcol {

// Writes `bytes` to PATH.tmp, flushes and closes it, then renames it over PATH. On any failure
// (no such folder, no permission, a full disk) PATH.tmp is removed, PATH is left as it was,
// and IoError names PATH and the system's reason.
void write_file_atomic(const std::string& path, const std::string& bytes);

}  // namespace lcol
