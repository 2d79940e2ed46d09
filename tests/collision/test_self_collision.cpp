// The hierarchy (with and without normal-cone culling) against the O(F^2) reference.
#include <gtest/gtest.h>

#include "collision/self_collision.h"
#include "mesh/errors.h"
#include "test_meshes.h"

using namespace lcol;
using lcol::testing::folded_grid;
using lcol::testing::grid;
using lcol::testing::jitter;
using lcol::testing::random_soup;
using lcol::testing::uv_sphere;

namespace {

CollisionRequest with_adjacent() {
  CollisionRequest r;
  r.adjacent = true;
  return r;
}

// Checks every query path against brute force on one pose; returns the pair count.
size_t expect_matches_brute_force(const TriMesh& ref, const Vertices& V, const std::string& what) {
  const CollisionResult bf = brute_force_self_collisions(V, ref.F, with_adjacent());
  for (bool cull : {true, false}) {
    DetectorOptions opt;
    opt.normal_cone_culling = cull;
    SelfCollisionDetector det(ref.F, ref.V, opt);
    const CollisionResult r = det.detect(V, with_adjacent());
    EXPECT_EQ(r.pairs, bf.pairs) << what << " cull=" << cull;
    EXPECT_EQ(r.adjacent_pairs, bf.adjacent_pairs) << what << " cull=" << cull;
    EXPECT_EQ(r.depths, bf.depths) << what;
    EXPECT_DOUBLE_EQ(r.energy, bf.energy) << what;
    EXPECT_EQ(det.collides(V), !bf.pairs.empty()) << what;
  }
  return bf.pairs.size();
}

}  // namespace

TEST(SelfCollision, RandomSoupsMatchBruteForce) {
  size_t total = 0;
  for (unsigned seed = 1; seed <= 6; ++seed) {
    const TriMesh m = random_soup(120, 200, seed);
    total += expect_matches_brute_force(m, m.V, "soup " + std::to_string(seed));
  }
  EXPECT_GT(total, 500u);  // soups are dense: plenty of pairs
}

TEST(SelfCollision, FoldedGridCoplanarOverlapsMatchBruteForce) {
  // Exactly coplanar fold (lift 0) and a fold lifted just off the plane (no collisions).
  const TriMesh flat = folded_grid(8, 0.0);
  EXPECT_GT(expect_matches_brute_force(flat, flat.V, "coplanar fold"), 50u);
  const TriMesh lifted = folded_grid(8, 0.125);
  EXPECT_EQ(expect_matches_brute_force(lifted, lifted.V, "lifted fold"), 0u);
  // The unfolded grid as reference, folded pose queried: refit path with a changed shape.
  const TriMesh g = grid(8);
  EXPECT_GT(expect_matches_brute_force(g, flat.V, "refit fold"), 50u);
}

TEST(SelfCollision, NoisySpheresMatchBruteForce) {
  const TriMesh s = uv_sphere(14, 20);
  // The clean sphere is collision-free and every patch test may cull.
  EXPECT_EQ(expect_matches_brute_force(s, s.V, "sphere"), 0u);
  size_t total = 0;
  for (unsigned seed = 1; seed <= 4; ++seed) {
    Vertices V = s.V;
    jitter(V, 0.09, seed);
    total += expect_matches_brute_force(s, V, "noisy sphere " + std::to_string(seed));
  }
  EXPECT_GT(total, 10u);
}

TEST(SelfCollision, SquashedSphereCollidesWithItself) {
  // Press the sphere flat through itself: the poles cross, every cap triangle pair deep.
  const TriMesh s = uv_sphere(12, 16);
  Vertices V = s.V;
  for (int v = 0; v < V.rows(); ++v)
    if (s.V(v, 2) > 0.05) V(v, 2) -= 1.2;
  EXPECT_GT(expect_matches_brute_force(s, V, "squashed"), 20u);
}

TEST(SelfCollision, SliversAndTouchingTrianglesMatchBruteForce) {
  TriMesh g = grid(6);
  // Move interior vertices onto neighbouring edges: zero-area and sliver triangles.
  for (int v = 8; v < g.V.rows(); v += 5) g.V(v, 0) += 1.0;
  expect_matches_brute_force(grid(6), g.V, "slivers");  // the checks are inside
  // A second copy of a flat grid lying in the same plane, sharing no vertex.
  TriMesh two;
  const TriMesh a = grid(4);
  two.V.resize(2 * a.V.rows(), 3);
  two.V << a.V, a.V.rowwise() + Eigen::RowVector3d(0.5, 0.5, 0);
  two.F.resize(2 * a.F.rows(), 3);
  two.F << a.F, a.F.array() + int(a.V.rows());
  EXPECT_GT(expect_matches_brute_force(two, two.V, "coplanar copies"), 30u);
  // Touching: the copy exactly on top (every triangle touches or overlaps its twin).
  Vertices touch = two.V;
  touch.bottomRows(a.V.rows()) = a.V;
  EXPECT_GT(expect_matches_brute_force(two, touch, "coincident copies"), 30u);
}

TEST(SelfCollision, EnergyIsSumOfSquaredDepthsSpreadOverSixVertices) {
  const TriMesh m = random_soup(60, 80, 11);
  const CollisionResult r = self_collisions(m.V, m.F);
  ASSERT_FALSE(r.pairs.empty());
  double sum = 0;
  for (double d : r.depths) {
    EXPECT_GE(d, 0.0);
    sum += d * d;
  }
  EXPECT_NEAR(r.energy, sum, 1e-12 * std::max(1.0, sum));
  EXPECT_NEAR(r.vertex_energy.sum(), sum, 1e-12 * std::max(1.0, sum));
  // A vertex in no colliding triangle has no energy.
  std::vector<char> in(m.V.rows(), 0);
  for (auto [a, b] : r.pairs)
    for (int k = 0; k < 3; ++k) in[m.F(a, k)] = in[m.F(b, k)] = 1;
  for (int v = 0; v < m.V.rows(); ++v)
    if (!in[v]) {
      EXPECT_EQ(r.vertex_energy[v], 0.0);
    }
}

TEST(SelfCollision, ManyPosesInParallelEqualSerial) {
  const TriMesh s = uv_sphere(14, 20);
  std::vector<Vertices> poses;
  for (unsigned seed = 0; seed < 16; ++seed) {
    poses.push_back(s.V);
    jitter(poses.back(), 0.05, 100 + seed);
  }
  SelfCollisionDetector det(s.F, s.V);
  const auto many = det.detect_many(poses);
  for (size_t i = 0; i < poses.size(); ++i) {
    const auto one = det.detect(poses[i]);
    EXPECT_EQ(many[i].pairs, one.pairs);
    EXPECT_EQ(many[i].energy, one.energy);
  }
}

TEST(SelfCollision, BadPosesAreRejected) {
  const TriMesh s = uv_sphere(6, 8);
  SelfCollisionDetector det(s.F, s.V);
  Vertices wrong(s.V.rows() - 1, 3);
  wrong.setZero();
  EXPECT_THROW(det.detect(wrong), TopologyError);
  Vertices nan = s.V;
  nan(3, 1) = std::nan("");
  EXPECT_THROW(det.detect(nan), InvalidArgument);
  Faces bad = s.F;
  bad(0, 0) = int(s.V.rows());
  EXPECT_THROW(SelfCollisionDetector(bad, s.V), InvalidArgument);
}
