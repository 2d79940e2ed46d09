// Tests of the FCL 0.7 baselines (src/collision/fcl_baseline.h).
#include "collision/fcl_baseline.h"

#include <fcl/narrowphase/detail/traversal/collision/intersect.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace {

using Pairs = std::vector<std::array<int, 2>>;
using lcol::Faces;
using lcol::Vertices;

bool fcl_test_share_vertex(const Faces& F, int a, int b) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (F(a, i) == F(b, j)) return true;
  return false;
}

// O(F^2) reference: every pair a < b sharing no vertex that FCL's triangle test reports.
Pairs fcl_test_brute_force(const Vertices& V, const Faces& F) {
  Pairs out;
  auto p = [&](int f, int k) { return fcl::Vector3d(V.row(F(f, k)).transpose()); };
  for (int a = 0; a < F.rows(); ++a)
    for (int b = a + 1; b < F.rows(); ++b) {
      if (fcl_test_share_vertex(F, a, b)) continue;
      if (fcl::detail::Intersect<double>::intersect_Triangle(p(a, 0), p(a, 1), p(a, 2), p(b, 0),
                                                             p(b, 1), p(b, 2)))
        out.push_back({a, b});
    }
  return out;
}

// Minimal OBJ reader for the shared data (v and f lines, f corners "i", "i/j", "i//k",
// "i/j/k", polygons as fans). Local to this test so that it does not depend on the
// project's reader.
bool fcl_test_read_obj(const std::string& path, Vertices& V, Faces& F) {
  std::ifstream in(path);
  if (!in) return false;
  std::vector<std::array<double, 3>> vs;
  std::vector<std::array<int, 3>> fs;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string tag;
    if (!(ls >> tag)) continue;
    if (tag == "v") {
      std::array<double, 3> v{};
      ls >> v[0] >> v[1] >> v[2];
      vs.push_back(v);
    } else if (tag == "f") {
      std::vector<int> idx;
      std::string c;
      while (ls >> c) {
        int i = std::stoi(c.substr(0, c.find('/')));
        idx.push_back(i < 0 ? int(vs.size()) + i : i - 1);
      }
      for (size_t k = 2; k < idx.size(); ++k) fs.push_back({idx[0], idx[k - 1], idx[k]});
    }
  }
  V.resize(Eigen::Index(vs.size()), 3);
  for (size_t i = 0; i < vs.size(); ++i)
    for (int k = 0; k < 3; ++k) V(Eigen::Index(i), k) = vs[i][k];
  F.resize(Eigen::Index(fs.size()), 3);
  for (size_t i = 0; i < fs.size(); ++i)
    for (int k = 0; k < 3; ++k) F(Eigen::Index(i), k) = fs[i][k];
  return true;
}

std::string fcl_test_shared(const std::string& rel) {
  return std::string(LCOL_SHARED_DATA) + "/" + rel;
}

// Returns true and fills V, F for the hand-built mesh:
//   0 A: (0,0,0) (2,0,0) (0,2,0), in z = 0
//   1 C: shares the edge (2,0,0)-(0,2,0) with A
//   2 B: pierces A near (0.5, 0.5, 0); shares nothing with A
//   3 D: shares a corner with B, below A, touches nothing else
//   4 E: far away
//   5 G: shares the corner (0,0,0) with A and crosses A along x = y (dropped: shared vertex),
//        and pierces B (reported)
void fcl_test_hand_mesh(Vertices& V, Faces& F) {
  V.resize(11, 3);
  V << 0, 0, 0,         // 0
      2, 0, 0,          // 1
      0, 2, 0,          // 2
      2, 2, 0,          // 3
      0.5, 0.5, -1,     // 4
      0.6, 0.5, 1,      // 5
      0.5, 0.6, 1,      // 6
      0.5, 0, -2,       // 7
      1, 0.5, -2,       // 8
      0.9, 0.9, 1,      // 9
      0.9, 0.9, -1;     // 10
  V.conservativeResize(14, 3);
  V.row(11) << 10, 10, 10;
  V.row(12) << 11, 10, 10;
  V.row(13) << 10, 11, 10;
  F.resize(6, 3);
  F << 0, 1, 2,  // A
      1, 2, 3,   // C
      4, 5, 6,   // B
      4, 7, 8,   // D
      11, 12, 13,  // E
      0, 9, 10;  // G
}

TEST(FclBaseline, HandBuiltMeshReportsOnlyCrossingPairs) {
  Vertices V;
  Faces F;
  fcl_test_hand_mesh(V, F);
  const Pairs expected = {{{0, 2}}, {{2, 5}}};
  EXPECT_EQ(fcl_test_brute_force(V, F), expected);
  EXPECT_EQ(lcol::fcl_paper_self_collisions(V, F), expected);
  EXPECT_EQ(lcol::fcl_self_traversal_collisions(V, F), expected);
}

TEST(FclBaseline, TwoTrianglesCrossing) {
  Vertices V(6, 3);
  V << 0, 0, 0, 2, 0, 0, 0, 2, 0,  //
      0.5, 0.5, -1, 0.6, 0.5, 1, 0.5, 0.6, 1;
  Faces F(2, 3);
  F << 0, 1, 2, 3, 4, 5;
  const Pairs expected = {{{0, 1}}};
  EXPECT_EQ(lcol::fcl_paper_self_collisions(V, F), expected);
  EXPECT_EQ(lcol::fcl_self_traversal_collisions(V, F), expected);
  // Moved apart: nothing.
  V.block(3, 2, 3, 1).array() += 5.0;
  EXPECT_TRUE(lcol::fcl_paper_self_collisions(V, F).empty());
  EXPECT_TRUE(lcol::fcl_self_traversal_collisions(V, F).empty());
}

TEST(FclBaseline, EmptyAndSingleTriangle) {
  Vertices V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Faces F0(0, 3);
  EXPECT_TRUE(lcol::fcl_paper_self_collisions(V, F0).empty());
  EXPECT_TRUE(lcol::fcl_self_traversal_collisions(V, F0).empty());
  Faces F1(1, 3);
  F1 << 0, 1, 2;
  EXPECT_TRUE(lcol::fcl_paper_self_collisions(V, F1).empty());
  EXPECT_TRUE(lcol::fcl_self_traversal_collisions(V, F1).empty());
  // Two copies of the same triangle share all vertices: dropped.
  Faces F2(2, 3);
  F2 << 0, 1, 2, 2, 1, 0;
  EXPECT_TRUE(lcol::fcl_paper_self_collisions(V, F2).empty());
  EXPECT_TRUE(lcol::fcl_self_traversal_collisions(V, F2).empty());
}

TEST(FclBaseline, RejectsOutOfRangeIndices) {
  Vertices V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Faces F(2, 3);
  F << 0, 1, 2, 0, 1, 3;
  EXPECT_ANY_THROW(lcol::fcl_paper_self_collisions(V, F));
  EXPECT_ANY_THROW(lcol::fcl_self_traversal_collisions(V, F));
}

// Random soup in the unit cube: small triangles, a third of them reusing a corner of an
// earlier triangle (so the shared-vertex filter matters).
void fcl_test_random_soup(unsigned seed, int num_tris, Vertices& V, Faces& F) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0), off(-0.15, 0.15);
  std::vector<std::array<double, 3>> vs;
  F.resize(num_tris, 3);
  for (int t = 0; t < num_tris; ++t) {
    const std::array<double, 3> c = {u01(rng), u01(rng), u01(rng)};
    for (int k = 0; k < 3; ++k) {
      vs.push_back({c[0] + off(rng), c[1] + off(rng), c[2] + off(rng)});
      F(t, k) = int(vs.size()) - 1;
    }
    if (t > 0 && u01(rng) < 0.35) {
      std::uniform_int_distribution<int> pick(0, 3 * t - 1);
      F(t, std::uniform_int_distribution<int>(0, 2)(rng)) = pick(rng);
    }
  }
  V.resize(Eigen::Index(vs.size()), 3);
  for (size_t i = 0; i < vs.size(); ++i)
    for (int k = 0; k < 3; ++k) V(Eigen::Index(i), k) = vs[i][k];
}

TEST(FclBaseline, RandomSoupMatchesBruteForce) {
  for (unsigned seed : {1u, 2u, 3u, 12345u}) {
    Vertices V;
    Faces F;
    fcl_test_random_soup(seed, 200, V, F);
    const Pairs ref = fcl_test_brute_force(V, F);
    ASSERT_GT(ref.size(), 10u) << "seed " << seed;
    EXPECT_EQ(lcol::fcl_paper_self_collisions(V, F), ref) << "seed " << seed;
    EXPECT_EQ(lcol::fcl_self_traversal_collisions(V, F), ref) << "seed " << seed;
  }
}

TEST(FclBaseline, ScapeBothMethodsAgree) {
  namespace fs = std::filesystem;
  if (!fs::exists(fcl_test_shared("scape/1.obj"))) GTEST_SKIP() << "no SCAPE data";
  Faces F0;
  int colliding = 0;
  for (int i = 1; i <= 71; ++i) {
    Vertices V;
    Faces F;
    ASSERT_TRUE(fcl_test_read_obj(fcl_test_shared("scape/" + std::to_string(i) + ".obj"), V, F));
    ASSERT_EQ(V.rows(), 2161);
    ASSERT_EQ(F.rows(), 4318);
    if (i == 1) F0 = F;
    ASSERT_TRUE(F == F0) << "pose " << i;
    const Pairs paper = lcol::fcl_paper_self_collisions(V, F);
    const Pairs trav = lcol::fcl_self_traversal_collisions(V, F);
    EXPECT_EQ(paper, trav) << "pose " << i;
    // O(F^2) reference (~0.3 s a pose) on the colliding poses and on pose 1.
    if (!paper.empty() || i == 1) {
      EXPECT_EQ(paper, fcl_test_brute_force(V, F)) << "pose " << i;
    }
    if (!paper.empty()) {
      ++colliding;
      std::cout << "[ SCAPE   ] pose " << i << ".obj: " << paper.size() << " pairs\n";
    }
  }
  std::cout << "[ SCAPE   ] " << colliding << " of 71 poses collide\n";
  // FCL 0.7 finds poses 8 (69 pairs) and 71 (70 pairs).
  EXPECT_EQ(colliding, 2);
}

}  // namespace
