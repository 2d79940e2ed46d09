#include "mesh/share_dir.h"

#include <filesystem>
#include <system_error>

namespace lcol {

std::string installed_share_dir() {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec || self.empty()) return "";
  const fs::path share = (self.parent_path() / ".." / "share" / "lcollision").lexically_normal();
  return fs::is_directory(share, ec) ? share.string() : "";
}

}  // namespace lcol
