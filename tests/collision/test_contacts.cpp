// Contact regions and types (collision/contacts.h) against a brute-force reading of the
// definition: all-pairs shortest paths (Floyd-Warshall) for the geodesic distances, and the
// exact detector's pairs for the types.
#include <gtest/gtest.h>

#include <limits>
#include <set>
#include <vector>

#include "collision/contacts.h"
#include "collision/self_collision.h"
#include "mesh/errors.h"
#include "test_meshes.h"

using namespace lcol;
using lcol::testing::folded_grid;
using lcol::testing::grid;
using lcol::testing::jitter;

namespace {

std::vector<std::vector<double>> floyd(const TriMesh& m) {
  const int n = int(m.V.rows());
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<std::vector<double>> d(size_t(n), std::vector<double>(size_t(n), inf));
  for (int i = 0; i < n; ++i) d[size_t(i)][size_t(i)] = 0;
  for (int f = 0; f < m.F.rows(); ++f)
    for (int e = 0; e < 3; ++e) {
      const int a = m.F(f, e), b = m.F(f, (e + 1) % 3);
      const double w = (m.V.row(a) - m.V.row(b)).norm();
      d[size_t(a)][size_t(b)] = std::min(d[size_t(a)][size_t(b)], w);
      d[size_t(b)][size_t(a)] = d[size_t(a)][size_t(b)];
    }
  for (int k = 0; k < n; ++k)
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        d[size_t(i)][size_t(j)] = std::min(d[size_t(i)][size_t(j)], d[size_t(i)][size_t(k)] + d[size_t(k)][size_t(j)]);
  return d;
}

}  // namespace

TEST(ContactRegions, SeedsAreGeodesicFarthestPointsAndRegionsTheNearestSeed) {
  TriMesh m = grid(7);
  jitter(m.V, 0.2, 3);  // break the grid's ties
  const auto d = floyd(m);
  for (int R : {1, 2, 5, 12}) {
    const ContactRegions cr(m.V, m.F, R);
    ASSERT_EQ(cr.regions(), R);
    ASSERT_EQ(int(cr.seeds().size()), R);
    EXPECT_EQ(cr.seeds()[0], 0);
    const int n = int(m.V.rows());
    // Each seed is the vertex farthest from the earlier ones (ties: the lower index).
    for (int k = 1; k < R; ++k) {
      int want = -1;
      double wd = -1;
      for (int v = 0; v < n; ++v) {
        double dv = std::numeric_limits<double>::infinity();
        for (int j = 0; j < k; ++j) dv = std::min(dv, d[size_t(cr.seeds()[size_t(j)])][size_t(v)]);
        if (dv > wd + 1e-12) wd = dv, want = v;
      }
      EXPECT_EQ(cr.seeds()[size_t(k)], want) << "R " << R << " seed " << k;
    }
    // Every vertex is in the region of its nearest seed; the seeds in their own.
    for (int v = 0; v < n; ++v) {
      const int r = cr.vertex_region()[size_t(v)];
      ASSERT_GE(r, 0);
      ASSERT_LT(r, R);
      for (int j = 0; j < R; ++j)
        EXPECT_LE(d[size_t(cr.seeds()[size_t(r)])][size_t(v)], d[size_t(cr.seeds()[size_t(j)])][size_t(v)] + 1e-12);
    }
    for (int k = 0; k < R; ++k) EXPECT_EQ(cr.vertex_region()[size_t(cr.seeds()[size_t(k)])], k);
    for (int f = 0; f < m.F.rows(); ++f) EXPECT_EQ(cr.face_region()[size_t(f)], cr.vertex_region()[size_t(m.F(f, 0))]);
    // Deterministic.
    const ContactRegions again(m.V, m.F, R);
    EXPECT_EQ(again.vertex_region(), cr.vertex_region());
  }
}

TEST(ContactRegions, UnreachedComponentsGetSeedsFirst) {
  // Two grids side by side, not connected: the second seed lies in the other one.
  TriMesh a = grid(3), b = grid(3);
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, (b.V.rowwise() + Eigen::RowVector3d(10, 0, 0));
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + int(a.V.rows())).matrix();
  const ContactRegions cr(m.V, m.F, 2);
  EXPECT_EQ(cr.seeds()[1], int(a.V.rows()));  // the lowest index of the unreached grid
  for (int v = 0; v < m.V.rows(); ++v) EXPECT_EQ(cr.vertex_region()[size_t(v)], v < a.V.rows() ? 0 : 1);
  // One region for two components: the unreached one stays in region 0.
  const ContactRegions one(m.V, m.F, 1);
  for (int r : one.vertex_region()) EXPECT_EQ(r, 0);
}

TEST(ContactRegions, TypeIndexIsABijectionOntoTheUpperTriangle) {
  TriMesh m = grid(4);
  for (int R : {1, 2, 3, 7, 25}) {
    const ContactRegions cr(m.V, m.F, R);
    EXPECT_EQ(cr.types(), R * (R + 1) / 2);
    EXPECT_EQ(cr.types(), contact_types(R));
    EXPECT_EQ(cr.row_bytes(), (cr.types() + 7) / 8);
    std::set<int> seen;
    int expect = 0;
    for (int a = 0; a < R; ++a)
      for (int b = a; b < R; ++b) {
        const int t = cr.type_index(a, b);
        EXPECT_EQ(t, expect++);  // row-major over the upper triangle
        EXPECT_EQ(cr.type_index(b, a), t);
        const ContactTypePair ab = contact_type_pair(R, t);  // the inverse
        EXPECT_EQ(ab.a, a);
        EXPECT_EQ(ab.b, b);
        seen.insert(t);
      }
    EXPECT_EQ(int(seen.size()), cr.types());
    EXPECT_THROW(cr.type_index(R, 0), InvalidArgument);
    EXPECT_THROW(cr.type_index(0, -1), InvalidArgument);
    EXPECT_THROW(contact_type_pair(R, cr.types()), InvalidArgument);
    EXPECT_THROW(contact_type_pair(R, -1), InvalidArgument);
  }
  EXPECT_THROW(contact_type_pair(0, 0), InvalidArgument);
  // Most missed first, ties to the lower type, fully found types left out, at most n.
  const std::vector<std::int64_t> pos = {5, 9, 3, 0, 7}, hits = {2, 9, 0, 0, 4};
  EXPECT_EQ(most_missed_types(pos, hits, 10), (std::vector<int>{0, 2, 4}));
  EXPECT_EQ(most_missed_types(pos, hits, 2), (std::vector<int>{0, 2}));
  EXPECT_TRUE(most_missed_types(pos, hits, 0).empty());
  EXPECT_THROW(most_missed_types(pos, {1}, 3), InvalidArgument);
  EXPECT_THROW(most_missed_types(pos, hits, -1), InvalidArgument);
}

TEST(ContactRegions, MarkSetsTheTypesOfTheDetectorsPairs) {
  // A grid folded onto itself and lifted a little, then jittered: many intersecting pairs
  // between its two halves.
  TriMesh m = folded_grid(8, 0.0);
  jitter(m.V, 0.15, 11);
  const SelfCollisionDetector det(m.F, m.V);
  const CollisionResult r = det.detect(m.V);
  ASSERT_FALSE(r.pairs.empty());
  TriMesh flat = grid(8);  // the regions of the unfolded reference
  for (int R : {1, 4, 9}) {
    const ContactRegions cr(flat.V, flat.F, R);
    std::vector<std::uint8_t> row(size_t(cr.row_bytes()), 0xff);
    cr.mark(r, row.data());
    std::set<int> want;
    for (const auto& p : r.pairs)
      want.insert(cr.type_index(cr.face_region()[size_t(p[0])], cr.face_region()[size_t(p[1])]));
    for (int t = 0; t < cr.types(); ++t) EXPECT_EQ(contact_bit(row.data(), t), want.count(t) == 1) << t;
    for (int b = cr.types(); b < 8 * cr.row_bytes(); ++b) EXPECT_FALSE(contact_bit(row.data(), b));  // padding clear
    if (R == 1) {
      EXPECT_EQ(want, std::set<int>{0});
    }
  }
  // A free pose marks nothing.
  const ContactRegions cr(flat.V, flat.F, 4);
  std::vector<std::uint8_t> row(size_t(cr.row_bytes()), 0xff);
  cr.mark(det.detect(flat.V), row.data());
  for (auto b : row) EXPECT_EQ(b, 0);
  CollisionResult bad;
  bad.pairs.push_back({0, int(flat.F.rows())});
  EXPECT_THROW(cr.mark(bad, row.data()), InvalidArgument);
}

TEST(ContactRegions, BadInputIsRefused) {
  TriMesh m = grid(2);
  EXPECT_THROW(ContactRegions(m.V, m.F, 0), InvalidArgument);
  EXPECT_THROW(ContactRegions(m.V, m.F, int(m.V.rows()) + 1), InvalidArgument);
  Faces F = m.F;
  F(0, 1) = int(m.V.rows());
  EXPECT_THROW(ContactRegions(m.V, F, 2), InvalidArgument);
  Vertices V = m.V;
  V(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ContactRegions(V, m.F, 2), InvalidArgument);
  Vertices same = Vertices::Zero(3, 3);  // all vertices coincide: one distinct seed
  Faces one(1, 3);
  one << 0, 1, 2;
  EXPECT_THROW(ContactRegions(same, one, 2), InvalidArgument);
}
