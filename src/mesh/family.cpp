// Mesh families: listing a folder in natural order and loading many poses of one topology.
#include "mesh/family.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cctype>
#include <exception>
#include <filesystem>
#include <system_error>

#include "mesh/errors.h"
#include "mesh/hash.h"
#include "mesh/input_file.h"
#include "mesh/io.h"

namespace lcol {

namespace fs = std::filesystem;

namespace {

bool is_digit(char c) { return c >= '0' && c <= '9'; }

// Natural order: runs of digits compare by numeric value ("2" < "10", "0002" == "2" in
// value), everything else byte by byte. Equal under that order, the plain string order
// decides, so the result is a strict total order.
bool natural_less(const std::string& a, const std::string& b) {
  std::size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (is_digit(a[i]) && is_digit(b[j])) {
      std::size_t ie = i, je = j;
      while (ie < a.size() && is_digit(a[ie])) ++ie;
      while (je < b.size() && is_digit(b[je])) ++je;
      std::size_t is = i, js = j;  // skip leading zeros
      while (is + 1 < ie && a[is] == '0') ++is;
      while (js + 1 < je && b[js] == '0') ++js;
      const std::size_t la = ie - is, lb = je - js;
      if (la != lb) return la < lb;  // more significant digits: larger number
      const int c = a.compare(is, la, b, js, lb);
      if (c != 0) return c < 0;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return static_cast<unsigned char>(a[i]) < static_cast<unsigned char>(b[j]);
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return (a.size() - i) < (b.size() - j);
  return a < b;
}

bool is_mesh_extension(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return char(std::tolower(c)); });
  return ext == ".obj" || ext == ".ply" || ext == ".off";
}

std::string triple(const Faces& F, Eigen::Index f) {
  return "(" + std::to_string(F(f, 0)) + ", " + std::to_string(F(f, 1)) + ", " +
         std::to_string(F(f, 2)) + ")";
}

}  // namespace

std::string topology_mismatch(const TriMesh& m, const TriMesh& ref, const std::string& file,
                              const std::string& ref_file) {
  if (m.V.rows() != ref.V.rows())
    return file + ": " + std::to_string(m.V.rows()) + " vertices, expected " +
           std::to_string(ref.V.rows()) + " as in " + ref_file;
  const Eigen::Index common = std::min(m.F.rows(), ref.F.rows());
  for (Eigen::Index f = 0; f < common; ++f)
    if (m.F.row(f) != ref.F.row(f))
      return file + ": face " + std::to_string(f) + " is " + triple(m.F, f) + ", expected " +
             triple(ref.F, f) + " as in " + ref_file + " (faces and vertices counted from 0)";
  if (m.F.rows() != ref.F.rows())
    return file + ": " + std::to_string(m.F.rows()) + " faces, expected " +
           std::to_string(ref.F.rows()) + " as in " + ref_file;
  return {};
}

std::vector<std::string> list_mesh_files(const std::string& folder) {
  std::error_code ec;
  fs::directory_iterator it(folder, ec);
  if (ec) throw IoError(folder, "cannot list folder: " + ec.message());
  std::vector<std::string> names;
  for (const fs::directory_entry& entry : it) {
    if (!is_mesh_extension(entry.path())) continue;
    // A folder is not a file of the family; any other entry named as a mesh that is no
    // regular file (a FIFO, a socket, a dangling link) is refused, not skipped: leaving it out
    // would silently change the family.
    std::error_code type_ec;
    if (entry.is_directory(type_ec)) continue;
    if (!entry.is_regular_file(type_ec)) require_regular_file(entry.path().string(), "a mesh file");
    names.push_back(entry.path().filename().string());
  }
  if (names.empty()) throw Error(folder + ": no mesh file (.obj, .ply, .off) in this folder");
  std::sort(names.begin(), names.end(), natural_less);
  std::vector<std::string> files;
  files.reserve(names.size());
  for (const auto& n : names) files.push_back((fs::path(folder) / n).string());
  return files;
}

MeshFamily load_family(const std::vector<std::string>& files) {
  if (files.empty()) throw InvalidArgument("load_family: no files given");
  const TriMesh first = read_mesh(files[0]);

  MeshFamily fam;
  fam.files = files;
  fam.poses.resize(files.size());
  fam.poses[0] = first.V;

  // Each remaining file is parsed and checked on its own; failures are recorded per file
  // and the first one in file order is rethrown, so the error does not depend on timing.
  std::vector<std::exception_ptr> errors(files.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(1, files.size()),
                    [&](const tbb::blocked_range<std::size_t>& range) {
                      for (std::size_t i = range.begin(); i != range.end(); ++i) {
                        try {
                          TriMesh m = read_mesh(files[i]);
                          const std::string why = topology_mismatch(m, first, files[i], files[0]);
                          if (!why.empty()) throw TopologyError(why);
                          fam.poses[i] = std::move(m.V);
                        } catch (...) {
                          errors[i] = std::current_exception();
                        }
                      }
                    });
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  fam.F = first.F;
  return fam;
}

std::vector<std::string> family_file_list(const std::string& folder_or_file) {
  std::error_code ec;
  if (fs::is_directory(folder_or_file, ec)) return list_mesh_files(folder_or_file);
  if (fs::exists(folder_or_file, ec)) return {folder_or_file};
  throw IoError(folder_or_file, "no such file or folder");
}

MeshFamily load_family(const std::string& folder_or_file) {
  return load_family(family_file_list(folder_or_file));
}

std::string family_files_hash(const std::vector<std::string>& files) {
  Fnv1a64 h;
  std::vector<char> buf(1 << 20);
  for (const std::string& f : files) {
    const std::string name = fs::path(f).filename().string();
    h.add(name.data(), name.size() + 1);  // with its terminating zero: "ab" + "c" != "a" + "bc"
    InputFile in(f, "a mesh file");
    const std::uint64_t size = in.size();
    h.add(&size, sizeof size);
    std::uint64_t read = 0;
    for (std::size_t n; (n = in.read(buf.data(), buf.size())) > 0;) {
      h.add(buf.data(), n);
      read += std::uint64_t(n);
    }
    if (read != size)
      throw IoError(f, "read " + std::to_string(read) + " of its " + std::to_string(size) +
                           " bytes (hashing the family; was it changed meanwhile?)");
  }
  return h.hex();
}

int reference_pose(const MeshFamily& family, const std::string& file) {
  if (file.empty()) return 0;
  std::error_code ec;
  const auto want = std::filesystem::weakly_canonical(file, ec);
  for (size_t i = 0; i < family.files.size(); ++i) {
    std::error_code ec2;
    if ((!ec && std::filesystem::weakly_canonical(family.files[i], ec2) == want && !ec2) ||
        std::filesystem::path(family.files[i]).filename() == std::filesystem::path(file).filename())
      return int(i);
  }
  throw InvalidArgument("--reference " + file + " is not a file of the family (" +
                        std::to_string(family.files.size()) + " files)");
}

}  // namespace lcol
