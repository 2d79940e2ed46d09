// Region distances (collision/region_distances.h) against a brute-force reading of the
// definition, and the farthest-point sample they share with the clearance.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "collision/clearance.h"
#include "collision/contacts.h"
#include "collision/region_distances.h"
#include "mesh/errors.h"
#include "test_meshes.h"

using namespace lcol;
using lcol::testing::grid;
using lcol::testing::jitter;

namespace {

// Per type: the definition over the given key vertices, pair by pair.
std::vector<double> brute(const Vertices& R, const Vertices& V, const ContactRegions& cr,
                          const std::vector<int>& keys) {
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> out(size_t(cr.types()), inf);
  const auto& reg = cr.vertex_region();
  for (size_t x = 0; x < keys.size(); ++x)
    for (size_t y = x + 1; y < keys.size(); ++y) {
      const int i = keys[x], j = keys[y], a = reg[size_t(i)], b = reg[size_t(j)];
      const double d = (V.row(i) - V.row(j)).norm(), r = (R.row(i) - R.row(j)).norm();
      if (a == b && r == 0) continue;
      double& o = out[size_t(cr.type_index(a, b))];
      o = std::min(o, a == b ? d / r : d);
    }
  return out;
}

// A pose of the grid: the sheet bent along x (a smooth, non-rigid deformation).
Vertices bent(const Vertices& R, double k) {
  Vertices V = R;
  for (int i = 0; i < R.rows(); ++i) {
    const double x = R(i, 0);
    V(i, 0) = std::sin(k * x) / k;
    V(i, 2) = R(i, 2) + (1 - std::cos(k * x)) / k;
  }
  return V;
}

}  // namespace

TEST(FarthestPointSample, StartsAtZeroTakesTheFarthestAndStopsAtTheVertexCount) {
  Vertices P(5, 3);
  P << 0, 0, 0,   // 0
      1, 0, 0,    // 1
      10, 0, 0,   // 2: farthest from 0
      5, 0, 0,    // 3: then farthest from {0, 2}
      5, 0, 0;    // 4: coincides with 3
  EXPECT_EQ(farthest_point_sample(P, 3), (std::vector<int>{0, 2, 3}));
  // All that differ: the fifth would coincide with a chosen vertex.
  EXPECT_EQ(farthest_point_sample(P, 10), (std::vector<int>{0, 2, 3, 1}));
  EXPECT_TRUE(farthest_point_sample(P, 0).empty());
}

TEST(RegionDistances, MatchBruteForceOverEveryVertexAndAKeySubset) {
  TriMesh m = grid(8);
  jitter(m.V, 0.15, 5);
  const ContactRegions cr(m.V, m.F, 5);
  const Vertices V = bent(m.V, 0.9);
  for (int keys : {1000, 20}) {
    RegionDistanceOptions o;
    o.keys = keys;
    const RegionDistances rd(m.V, cr, o);
    ASSERT_EQ(rd.types(), 15);
    EXPECT_EQ(rd.keys(), farthest_point_sample(m.V, keys));
    std::vector<double> got(15);
    rd.distances(V, got.data());
    const std::vector<double> want = brute(m.V, V, cr, rd.keys());
    for (int t = 0; t < 15; ++t) {
      if (std::isinf(want[size_t(t)])) {
        EXPECT_TRUE(std::isinf(got[size_t(t)])) << "type " << t;
      } else {
        EXPECT_NEAR(got[size_t(t)], want[size_t(t)], 1e-12 * (1 + want[size_t(t)])) << "type " << t << " keys " << keys;
      }
    }
  }
}

TEST(RegionDistances, RigidMotionsKeepThemAndTheRestPoseHasUnitRatios) {
  TriMesh m = grid(7);
  jitter(m.V, 0.2, 9);
  const ContactRegions cr(m.V, m.F, 4);
  const RegionDistances rd(m.V, cr);
  const int T = rd.types();
  std::vector<double> rest(static_cast<size_t>(T)), a(static_cast<size_t>(T)), b(static_cast<size_t>(T));
  rd.distances(m.V, rest.data());
  for (int t = 0; t < T; ++t) {
    const ContactTypePair p = contact_type_pair(4, t);
    if (p.a == p.b && std::isfinite(rest[size_t(t)])) {
      EXPECT_NEAR(rest[size_t(t)], 1.0, 1e-12) << "a region at rest is not compressed";
    }
  }
  const Vertices V = bent(m.V, 1.3);
  rd.distances(V, a.data());
  // Rotate by 0.7 rad about (1, 2, 3) / |.| and translate.
  const Eigen::Matrix3d Rm = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Vertices W = (V * Rm.transpose()).rowwise() + Eigen::RowVector3d(3, -1, 2);
  rd.distances(W, b.data());
  for (int t = 0; t < T; ++t) EXPECT_NEAR(a[size_t(t)], b[size_t(t)], 1e-9) << "type " << t;
  // Bending brings the sheet's far ends nearer: some distance between regions shrinks.
  bool nearer = false;
  for (int t = 0; t < T; ++t) {
    const ContactTypePair p = contact_type_pair(4, t);
    if (p.a != p.b && std::isfinite(a[size_t(t)]) && a[size_t(t)] < rest[size_t(t)] - 1e-6) nearer = true;
  }
  EXPECT_TRUE(nearer);
}

TEST(RegionDistances, TargetsAreTheCappedLogOfTheScaledValues) {
  TriMesh m = grid(6);
  jitter(m.V, 0.1, 2);
  const ContactRegions cr(m.V, m.F, 3);
  const RegionDistances rd(m.V, cr);
  // Half the largest extent of the grid's bounding box.
  const double h = (m.V.colwise().maxCoeff() - m.V.colwise().minCoeff()).maxCoeff();
  EXPECT_DOUBLE_EQ(rd.scale(), 0.5 * h);
  const Vertices V = bent(m.V, 1.1);
  std::vector<double> d(static_cast<size_t>(rd.types()));
  std::vector<float> t(static_cast<size_t>(rd.types()));
  rd.distances(V, d.data());
  rd.targets(V, t.data());
  for (int k = 0; k < rd.types(); ++k) {
    const ContactTypePair p = contact_type_pair(3, k);
    const double x = p.a == p.b ? d[size_t(k)] : d[size_t(k)] / rd.scale();
    EXPECT_FLOAT_EQ(t[size_t(k)], float(std::log(std::min(x, 1.0) + 0.01))) << "type " << k;
    EXPECT_LE(t[size_t(k)], float(std::log(1.01)) + 1e-6f);
  }
}

TEST(RegionDistances, BadInputsAreTypedErrors) {
  TriMesh m = grid(5);
  const ContactRegions cr(m.V, m.F, 3);
  RegionDistanceOptions o;
  o.keys = 1;
  EXPECT_THROW(RegionDistances(m.V, cr, o), InvalidArgument);
  const TriMesh other = grid(4);
  EXPECT_THROW(RegionDistances(other.V, cr), InvalidArgument);  // regions of another vertex count
  Vertices nan_ref = m.V;
  nan_ref(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(RegionDistances(nan_ref, cr), InvalidArgument);
  const RegionDistances rd(m.V, cr);
  std::vector<double> out(static_cast<size_t>(rd.types()));
  EXPECT_THROW(rd.distances(other.V, out.data()), TopologyError);
  Vertices bad = m.V;
  bad(rd.keys()[1], 2) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(rd.distances(bad, out.data()), InvalidArgument);
}
