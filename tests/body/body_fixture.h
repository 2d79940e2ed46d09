// Shared, lazily loaded bodies for the body tests (loading and decimating once per process).
#pragma once
#include <gtest/gtest.h>

#include <array>
#include <filesystem>
#include <map>
#include <fstream>
#include <random>
#include <string>

#include "body/body.h"

namespace lcol::test {

inline const Body& full_body() {
  static const Body b = Body::load();
  return b;
}

inline const Body& decimated_body() {
  static const Body b = [] {
    BodyOptions o;
    o.vertices = 2500;
    return Body::load(o);
  }();
  return b;
}

inline std::string asset(const std::string& name) {
  return (std::filesystem::path(default_asset_dir()) / "makehuman" / name).string();
}

// A file with `text` in a fresh temporary folder (removed by the OS / left for inspection).
inline std::string temp_file(const std::string& name, const std::string& text) {
  static const std::filesystem::path dir = [] {
    std::random_device rd;
    auto d = std::filesystem::temp_directory_path() /
             ("lcol_body_test_" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(d);
    return d;
  }();
  const std::string path = (dir / name).string();
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

// The mirror image x -> -x of every vertex, as a permutation: mirror[v] is the vertex at the
// mirrored position of v (the MakeHuman base mesh is exactly symmetric). Empty if not.
inline std::vector<int> mirror_map(const Vertices& V) {
  std::map<std::array<double, 3>, int> at;
  for (Eigen::Index v = 0; v < V.rows(); ++v) at[{V(v, 0), V(v, 1), V(v, 2)}] = int(v);
  std::vector<int> m(size_t(V.rows()));
  for (Eigen::Index v = 0; v < V.rows(); ++v) {
    auto it = at.find({V(v, 0) == 0 ? 0.0 : -V(v, 0), V(v, 1), V(v, 2)});
    if (it == at.end()) return {};
    m[size_t(v)] = it->second;
  }
  return m;
}

}  // namespace lcol::test
