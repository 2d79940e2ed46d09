// Helpers shared by the mesh tests: temporary folders, small meshes, error expectations.
#pragma once
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <string>

#include "mesh/errors.h"
#include "mesh/mesh.h"

namespace lcol::test {

namespace fs = std::filesystem;

inline const std::string kScape = LCOL_SHARED_DATA "/scape";
inline const std::string kMalformed = LCOL_TEST_DATA "/malformed";

inline bool scape_available() { return fs::exists(kScape + "/1.obj"); }
#define LCOL_REQUIRE_SCAPE()                                       \
  do {                                                             \
    if (!::lcol::test::scape_available())                          \
      GTEST_SKIP() << "no SCAPE data at " << ::lcol::test::kScape; \
  } while (0)

// A fresh, empty folder under ::testing::TempDir(), unique per test.
inline std::string temp_dir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  fs::path dir = fs::path(::testing::TempDir()) /
                 ("lcol_mesh_" + std::string(info->test_suite_name()) + "_" + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir.string();
}

inline std::string write_file(const std::string& path, const std::string& content) {
  std::ofstream f(path, std::ios::binary);
  f << content;
  return path;
}

inline std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// Bitwise equality of two vertex arrays (distinguishes -0.0 from 0.0, compares NaN bits).
inline bool bitwise_equal(const Vertices& a, const Vertices& b) {
  return a.rows() == b.rows() &&
         std::memcmp(a.data(), b.data(), sizeof(double) * std::size_t(a.size())) == 0;
}

// Vertices with awkward doubles (full 53-bit mantissas, -0, subnormals, huge and tiny
// magnitudes) and a random triangle list over them.
inline TriMesh awkward_mesh(int nv = 50, int nf = 80, unsigned seed = 7) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  TriMesh m;
  m.V.resize(nv, 3);
  for (int i = 0; i < nv; ++i)
    for (int k = 0; k < 3; ++k) m.V(i, k) = u(rng) * std::pow(10.0, double(int(rng() % 40) - 20));
  const double special[] = {-0.0,
                            4.9406564584124654e-324,
                            2.2250738585072014e-308,
                            1.7976931348623157e308,
                            -1e-300,
                            1.0 / 3.0,
                            0.1,
                            123456789.123456789};
  for (std::size_t s = 0; s < std::size(special); ++s) m.V(int(s) % nv, int(s) % 3) = special[s];
  m.F.resize(nf, 3);
  for (int f = 0; f < nf; ++f)
    do {  // three distinct corners (the readers reject a face that repeats a vertex)
      for (int k = 0; k < 3; ++k) m.F(f, k) = int(rng() % std::uint64_t(nv));
    } while (m.F(f, 0) == m.F(f, 1) || m.F(f, 1) == m.F(f, 2) || m.F(f, 0) == m.F(f, 2));
  return m;
}

// Runs fn, expects a ParseError whose what() contains every one of `parts` and whose line()
// equals `line` (-1: any line). Returns the message.
inline std::string expect_parse_error(const std::function<void()>& fn,
                                      std::initializer_list<std::string> parts,
                                      std::int64_t line = -1) {
  try {
    fn();
  } catch (const ParseError& e) {
    const std::string what = e.what();
    for (const auto& p : parts)
      EXPECT_NE(what.find(p), std::string::npos) << "'" << p << "' not in: " << what;
    if (line >= 0) {
      EXPECT_EQ(e.line(), line) << what;
    }
    return what;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ParseError, got: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected ParseError, nothing thrown";
  return {};
}

}  // namespace lcol::test
