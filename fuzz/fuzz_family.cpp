// libFuzzer target: lcol::load_family on a folder of up to 4 files cut from one input.
// The input is a sequence of files separated by the line "@@@@"; each file starts with one
// byte naming its format ('o' .obj, 'p' .ply, 'f' .off, anything else .obj). The files are
// written as 0.ext, 1.ext, ... into a scratch folder and loaded as a family (folder listing,
// natural order, parallel parsing, topology comparison with the first file).
#include <string_view>
#include <vector>

#include "fuzz_util.h"
#include "mesh/family.h"

namespace fs = std::filesystem;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const fs::path dir = lcol::fuzz::scratch_dir() / "family";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string_view in(reinterpret_cast<const char*>(data), size);
  constexpr std::string_view kSep = "\n@@@@\n";
  std::size_t pos = 0;
  int n = 0;
  while (n < 4) {
    std::size_t end = in.find(kSep, pos);
    if (end == std::string_view::npos) end = in.size();
    std::string_view chunk = in.substr(pos, end - pos);
    const char* ext = ".obj";
    if (!chunk.empty()) {
      if (chunk[0] == 'p') ext = ".ply";
      if (chunk[0] == 'f') ext = ".off";
      chunk.remove_prefix(1);
    }
    lcol::fuzz::write_file(dir / (std::to_string(n) + ext),
                           reinterpret_cast<const std::uint8_t*>(chunk.data()), chunk.size());
    ++n;
    if (end == in.size()) break;
    pos = end + kSep.size();
  }
  try {
    const lcol::MeshFamily fam = lcol::load_family(dir.string());
    if (fam.poses.size() != std::size_t(n) || fam.files.size() != std::size_t(n))
      lcol::fuzz::die("family of " + std::to_string(fam.poses.size()) + " poses from " +
                      std::to_string(n) + " files");
    for (const auto& V : fam.poses) {
      if (V.rows() != fam.num_vertices()) lcol::fuzz::die("poses of different sizes");
      lcol::fuzz::check_mesh(lcol::TriMesh{V, fam.F});
    }
  } catch (const lcol::Error& e) {
    lcol::fuzz::check_error(e, "");
  }
  return 0;
}
