// Decimated body and the self-collision share of sampled poses.
#include <gtest/gtest.h>

#include <tbb/parallel_for.h>

#include <atomic>
#include <map>
#include <set>

#include "body/decimate.h"
#include "body_fixture.h"
#include "collision/self_collision.h"
#include "mesh/errors.h"

namespace lcol {
namespace {

using test::decimated_body;
using test::full_body;

TEST(Decimate, ValidDeterministicBody) {
  const Body& b = decimated_body();
  ASSERT_TRUE(b.decimated());
  EXPECT_NEAR(b.num_vertices(), 2500, 250);
  const Faces& F = b.faces();
  std::set<std::array<int, 3>> seen;
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    std::array<int, 3> t = {F(f, 0), F(f, 1), F(f, 2)};
    for (int k : t) ASSERT_TRUE(k >= 0 && k < b.num_vertices());
    ASSERT_TRUE(t[0] != t[1] && t[1] != t[2] && t[0] != t[2]) << "face " << f;
    const Vec3 p = b.rest().row(t[0]), q = b.rest().row(t[1]), r = b.rest().row(t[2]);
    ASSERT_GT((q - p).cross(r - p).norm(), 0) << "degenerate face " << f;
    std::sort(t.begin(), t.end());
    ASSERT_TRUE(seen.insert(t).second) << "duplicate face " << f;
  }
  const DecimatedMesh& d = b.decimation();
  EXPECT_GT(d.min_triangle_area, 0);
  // The MakeHuman body skin is closed (genus 0) and stays closed: V - E + F = 2.
  EXPECT_TRUE(d.closed());
  EXPECT_EQ(b.num_vertices() * 3 - 6, F.rows() * 3 / 2);
  std::printf("decimated body: %d vertices, %ld faces, %s, %.3f s\n", b.num_vertices(),
              long(F.rows()), d.closed() ? "closed" : "open", d.seconds);
  RecordProperty("decimation_seconds", std::to_string(d.seconds));
  // The same result twice (bitwise).
  const DecimatedMesh again = decimate_mesh(full_body().rest(), full_body().faces());
  EXPECT_EQ(again.V, d.V);
  EXPECT_EQ(again.F, d.F);
  EXPECT_EQ(again.source_vertex, d.source_vertex);
  // The rest pose is free of self-collisions, as the full body's is.
  EXPECT_FALSE(SelfCollisionDetector(F, b.rest()).collides(b.rest()));
  EXPECT_FALSE(SelfCollisionDetector(full_body().faces(), full_body().rest()).collides(full_body().rest()));
}

TEST(Decimate, TransferredWeightsAreNormalisedAndLocal) {
  const Body& b = decimated_body();
  const SkinWeights& w = b.weights();
  ASSERT_EQ(w.num_vertices, b.num_vertices());
  const SkinWeights& full = full_body().weights();
  int same_main_bone = 0;
  for (int v = 0; v < w.num_vertices; ++v) {
    double sum = 0;
    ASSERT_LE(w.influences(v), 8);
    for (int k = w.offset[size_t(v)]; k < w.offset[size_t(v) + 1]; ++k) sum += w.weight[size_t(k)];
    ASSERT_NEAR(sum, 1.0, 1e-12);
    // Usually the main bone is that of the full-resolution vertex it descends from.
    auto main_bone = [](const SkinWeights& s, int u) {
      int best = -1;
      double bw = -1;
      for (int k = s.offset[size_t(u)]; k < s.offset[size_t(u) + 1]; ++k)
        if (s.weight[size_t(k)] > bw) bw = s.weight[size_t(k)], best = s.bone[size_t(k)];
      return best;
    };
    if (main_bone(w, v) == main_bone(full, b.decimation().source_vertex[size_t(v)])) ++same_main_bone;
  }
  EXPECT_GT(same_main_bone, 0.85 * w.num_vertices);
}

TEST(Decimate, BadInputThrows) {
  Vertices V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Faces F(1, 3);
  F << 0, 1, 5;
  EXPECT_THROW(decimate_mesh(V, F), InvalidArgument);
  F << 0, 1, 2;
  DecimationOptions o;
  o.target_vertices = 2;
  EXPECT_THROW(decimate_mesh(V, F, o), InvalidArgument);
}

// Share of sampled poses that self-collide (exact detector), per pose kind.
double colliding_share(const Body& b, int n, std::uint64_t seed) {
  const SelfCollisionDetector det(b.faces(), b.rest());
  std::vector<int> hit(static_cast<size_t>(n)), kind(static_cast<size_t>(n));
  tbb::parallel_for(0, n, [&](int i) {
    const PoseSample p = b.sample_pose(seed, std::uint64_t(i));
    kind[size_t(i)] = int(p.kind);
    hit[size_t(i)] = det.collides(b.skin(p.pose)) ? 1 : 0;
  });
  std::map<int, std::pair<int, int>> per;
  int total = 0;
  for (int i = 0; i < n; ++i) {
    per[kind[size_t(i)]].first += hit[size_t(i)];
    ++per[kind[size_t(i)]].second;
    total += hit[size_t(i)];
  }
  std::printf("%d vertices, seed %llu: %d of %d poses self-collide (%.1f%%):", b.num_vertices(),
              (unsigned long long)seed, total, n, 100.0 * total / n);
  for (auto& [k, c] : per) std::printf(" %s %d/%d", pose_kind_name(PoseKind(k)), c.first, c.second);
  std::printf("\n");
  return double(total) / n;
}

TEST(Decimate, SampledPosesSelfCollideSometimes) {
  const double dec = colliding_share(decimated_body(), 200, 1);
  EXPECT_GT(dec, 0.10);
  EXPECT_LT(dec, 0.90);
  RecordProperty("decimated_share", std::to_string(dec));
  const double full = colliding_share(full_body(), 100, 1);
  EXPECT_GT(full, 0.10);
  EXPECT_LT(full, 0.90);
  RecordProperty("full_share", std::to_string(full));
}

}  // namespace
}  // namespace lcol
