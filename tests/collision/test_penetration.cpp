// Penetration depth against known values and against an independent numeric search.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "collision/penetration.h"
#include "collision/tri_tri.h"

using lcol::Vec3;

namespace {
// min over many directions u of the smallest t with (t1 + t u) and t2 disjoint, by bisection
// on the exact intersection test: an upper bound of PD that converges to it.
double numeric_pd(const Vec3* a, const Vec3* b, int directions) {
  double best = INFINITY;
  const double golden = M_PI * (3 - std::sqrt(5.0));
  double hi0 = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) hi0 = std::max(hi0, (a[i] - b[j]).norm());
  hi0 *= 2;
  for (int i = 0; i < directions; ++i) {
    const double z = 1 - 2 * (i + 0.5) / directions, r = std::sqrt(1 - z * z);
    const Vec3 u(r * std::cos(golden * i), r * std::sin(golden * i), z);
    double lo = 0, hi = std::min(hi0, best);
    auto hit = [&](double t) {
      return lcol::triangles_intersect(a[0] + t * u, a[1] + t * u, a[2] + t * u, b[0], b[1], b[2]);
    };
    if (hit(hi)) continue;  // cannot beat the current best along u
    for (int k = 0; k < 50; ++k) {
      const double m = 0.5 * (lo + hi);
      (hit(m) ? lo : hi) = m;
    }
    best = std::min(best, hi);
  }
  return best;
}
double pd(const Vec3* a, const Vec3* b) {
  return lcol::triangle_penetration_depth(a[0], a[1], a[2], b[0], b[1], b[2]);
}
}  // namespace

TEST(PenetrationDepth, KnownValueOfAPiercingTriangle) {
  // A large horizontal triangle pierced by a vertical one reaching 0.1 below, 0.3 above:
  // the cheapest escape is lifting the vertical triangle by 0.1.
  const Vec3 a[3] = {Vec3(-10, -10, 0), Vec3(10, -10, 0), Vec3(0, 10, 0)};
  const Vec3 b[3] = {Vec3(0, 0, -0.1), Vec3(-1, 0, 0.3), Vec3(1, 0, 0.3)};
  EXPECT_NEAR(pd(a, b), 0.1, 1e-15);
  EXPECT_EQ(pd(a, b), pd(b, a));
}

TEST(PenetrationDepth, KnownValueOfCrossedEdges) {
  // Two triangles whose edges cross at right angles with an overlap of 0.2 along z.
  const Vec3 a[3] = {Vec3(-1, 0, 0.1), Vec3(1, 0, 0.1), Vec3(0, 0, 5)};
  const Vec3 b[3] = {Vec3(0, -1, -0.1), Vec3(0, 1, -0.1), Vec3(0, 0, -5)};
  // a spans z >= 0.1 on the line x... they do not touch: PD must be 0 only if disjoint.
  EXPECT_FALSE(lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2]));
  const Vec3 c[3] = {Vec3(-1, 0, -0.1), Vec3(1, 0, -0.1), Vec3(0, 0, 5)};
  const Vec3 d[3] = {Vec3(0, -1, 0.1), Vec3(0, 1, 0.1), Vec3(0, 0, -5)};
  ASSERT_TRUE(lcol::triangles_intersect(c[0], c[1], c[2], d[0], d[1], d[2]));
  EXPECT_NEAR(pd(c, d), 0.2, 1e-12);
  EXPECT_NEAR(pd(c, d), numeric_pd(c, d, 4000), 1e-3);
}

TEST(PenetrationDepth, CoplanarAndTouchingAreZero) {
  const Vec3 a[3] = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  const Vec3 b[3] = {Vec3(0.2, 0.2, 0), Vec3(1.2, 0.2, 0), Vec3(0.2, 1.2, 0)};
  EXPECT_EQ(pd(a, b), 0.0);
  const Vec3 c[3] = {Vec3(0.2, 0.2, 0), Vec3(0.2, 0.2, 1), Vec3(0.3, 0.2, 1)};  // touches
  EXPECT_EQ(pd(a, c), 0.0);
}

TEST(PenetrationDepth, MatchesNumericSearchAndIsSymmetric) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  int checked = 0;
  while (checked < 25) {
    Vec3 a[3], b[3];
    for (auto& v : a) v = Vec3(u(rng), u(rng), u(rng));
    for (auto& v : b) v = Vec3(u(rng), u(rng), u(rng)) * 0.6;
    if (!lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2])) continue;
    const double exact = pd(a, b);
    EXPECT_EQ(exact, pd(b, a));
    const double numeric = numeric_pd(a, b, 3000);
    // The numeric value is an upper bound (up to bisection precision) and close to it.
    EXPECT_LE(exact, numeric + 1e-9);
    EXPECT_NEAR(exact, numeric, 5e-3 * std::max(numeric, 1e-3)) << checked;
    ++checked;
  }
}
