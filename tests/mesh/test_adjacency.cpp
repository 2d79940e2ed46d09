// Adjacency structures against brute force, and closed-surface properties on SCAPE.
#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "mesh/adjacency.h"
#include "mesh/io.h"
#include "test_util.h"

namespace lcol::test {
namespace {

Faces icosahedron() {
  Faces F(20, 3);
  F << 0, 11, 5, 0, 5, 1, 0, 1, 7, 0, 7, 10, 0, 10, 11,  //
      1, 5, 9, 5, 11, 4, 11, 10, 2, 10, 7, 6, 7, 1, 8,   //
      3, 9, 4, 3, 4, 2, 3, 2, 6, 3, 6, 8, 3, 8, 9,       //
      4, 9, 5, 2, 4, 11, 6, 2, 10, 8, 6, 7, 9, 8, 1;
  return F;
}

// An open n x n grid of quads, each split into two triangles.
Faces grid(int n) {
  Faces F(2 * n * n, 3);
  int f = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const int a = i * (n + 1) + j, b = a + 1, c = a + n + 1, d = c + 1;
      F.row(f++) << a, b, d;
      F.row(f++) << a, d, c;
    }
  return F;
}

std::vector<int> csr_row(const std::vector<int>& offsets, const std::vector<int>& items, int v) {
  return std::vector<int>(items.begin() + offsets[std::size_t(v)],
                          items.begin() + offsets[std::size_t(v) + 1]);
}

void expect_matches_brute_force(const Faces& F, int nv) {
  const VertexFaceAdjacency vf = vertex_face_adjacency(F, nv);
  const auto ff = face_neighbours_by_vertex(F, nv);
  const VertexAdjacency vv = vertex_vertex_adjacency(F, nv);
  ASSERT_EQ(vf.offsets.size(), std::size_t(nv) + 1);
  ASSERT_EQ(vv.offsets.size(), std::size_t(nv) + 1);
  EXPECT_EQ(vf.faces.size(), std::size_t(3 * F.rows()));
  for (int v = 0; v < nv; ++v) {
    std::vector<int> faces;
    std::set<int> ring;
    for (int f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k)
        if (F(f, k) == v) {
          faces.push_back(f);
          ring.insert(F(f, (k + 1) % 3));
          ring.insert(F(f, (k + 2) % 3));
        }
    EXPECT_EQ(csr_row(vf.offsets, vf.faces, v), faces) << "vertex " << v;
    EXPECT_EQ(csr_row(vv.offsets, vv.vertices, v), std::vector<int>(ring.begin(), ring.end()))
        << "vertex " << v;
  }
  ASSERT_EQ(ff.size(), std::size_t(F.rows()));
  for (int a = 0; a < F.rows(); ++a) {
    std::vector<int> expected;
    for (int b = 0; b < F.rows(); ++b)
      if (b != a && shared_vertex_count(F, a, b) > 0) expected.push_back(b);
    EXPECT_EQ(ff[std::size_t(a)], expected) << "face " << a;
  }
}

TEST(Adjacency, IcosahedronMatchesBruteForce) {
  const Faces F = icosahedron();
  expect_matches_brute_force(F, 12);
  // Every icosahedron vertex has 5 neighbours and 5 faces; every face touches 9 others
  // (3 across edges, 6 more through the corners).
  const VertexAdjacency vv = vertex_vertex_adjacency(F, 12);
  for (int v = 0; v < 12; ++v)
    EXPECT_EQ(vv.offsets[std::size_t(v) + 1] - vv.offsets[std::size_t(v)], 5);
  for (const auto& n : face_neighbours_by_vertex(F, 12)) EXPECT_EQ(n.size(), 9u);
}

TEST(Adjacency, GridMatchesBruteForce) { expect_matches_brute_force(grid(6), 49); }

TEST(Adjacency, IsolatedVerticesHaveEmptyRows) {
  Faces F(1, 3);
  F << 1, 3, 4;
  expect_matches_brute_force(F, 6);
  EXPECT_THROW(vertex_face_adjacency(F, 4), InvalidArgument);  // index 4 out of range
}

TEST(Adjacency, ScapeIsAClosedGenusZeroSurface) {
  LCOL_REQUIRE_SCAPE();
  const TriMesh m = read_obj(kScape + "/1.obj");
  const int nv = int(m.V.rows());
  const auto vf = vertex_face_adjacency(m.F, nv);
  const auto vv = vertex_vertex_adjacency(m.F, nv);
  const auto ff = face_neighbours_by_vertex(m.F, nv);

  // Closed manifold: every vertex's faces form one fan around it, so it has as many
  // neighbours as faces; every edge has two faces, so #E = 3 #F / 2; genus 0: V - E + F = 2.
  for (int v = 0; v < nv; ++v) {
    const int faces = vf.offsets[std::size_t(v) + 1] - vf.offsets[std::size_t(v)];
    const int ring = vv.offsets[std::size_t(v) + 1] - vv.offsets[std::size_t(v)];
    EXPECT_GE(faces, 3) << "vertex " << v;
    EXPECT_EQ(faces, ring) << "vertex " << v;
  }
  const std::size_t edges = vv.vertices.size() / 2;
  EXPECT_EQ(2 * edges, std::size_t(3 * m.F.rows()));
  EXPECT_EQ(std::int64_t(nv) - std::int64_t(edges) + m.F.rows(), 2);

  // Face neighbourhoods: sorted, without self, symmetric, and exactly the faces sharing a vertex.
  for (int a = 0; a < int(ff.size()); ++a) {
    const auto& n = ff[std::size_t(a)];
    ASSERT_TRUE(std::is_sorted(n.begin(), n.end()));
    ASSERT_FALSE(std::binary_search(n.begin(), n.end(), a));
    for (int b : n) {
      ASSERT_GT(shared_vertex_count(m.F, a, b), 0);
      const auto& back = ff[std::size_t(b)];
      ASSERT_TRUE(std::binary_search(back.begin(), back.end(), a)) << a << " -> " << b;
    }
    std::size_t expected = 0;  // faces sharing a vertex, via the vertex-face lists
    std::set<int> around;
    for (int k = 0; k < 3; ++k)
      for (int f : csr_row(vf.offsets, vf.faces, m.F(a, k))) around.insert(f);
    expected = around.size() - 1;
    ASSERT_EQ(n.size(), expected) << "face " << a;
  }
}

}  // namespace
}  // namespace lcol::test
