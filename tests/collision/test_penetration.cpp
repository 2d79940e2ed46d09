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
// A random pair of triangles (a in [-1, 1]^3, b in [-0.6, 0.6]^3); true when they intersect.
bool random_pair(std::mt19937& rng, Vec3* a, Vec3* b) {
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < 3; ++i) a[i] = Vec3(u(rng), u(rng), u(rng));
  for (int i = 0; i < 3; ++i) b[i] = Vec3(u(rng), u(rng), u(rng)) * 0.6;
  return lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2]);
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
  // Exactly 0 also where the floating-point overlaps leave rounding (the audit's case: two
  // identical triangles on a tilted plane gave 1.4e-17), and for an edge resting on a face.
  const Vec3 t[3] = {Vec3(0.1, 0.7, 0.3), Vec3(1.3, -0.2, 0.9), Vec3(-0.4, 0.6, 1.7)};
  EXPECT_EQ(pd(t, t), 0.0);
  // On the plane z = (x + y) / 2 (exact in doubles): an edge of m lies in the face of f.
  const Vec3 f[3] = {Vec3(0, 0, 0), Vec3(4, 0, 2), Vec3(0, 4, 2)};
  const Vec3 m[3] = {Vec3(2, 0, 1), Vec3(1, 1, 1), Vec3(3, 1, 6)};
  ASSERT_TRUE(lcol::triangles_intersect(f[0], f[1], f[2], m[0], m[1], m[2]));
  EXPECT_EQ(pd(f, m), 0.0);
  EXPECT_EQ(pd(m, f), 0.0);
}

// The face normals come from each triangle's two shortest edges, whichever corner a triangle
// lists first, so the depth of a pair is the same bit for bit under every rotation of either
// triangle's corners (the normal of the first two edges in listed order gave last-bit
// differences on pairs whose depth lies along a face normal).
TEST(PenetrationDepth, CornerOrderDoesNotChangeABit) {
  std::mt19937 rng(99);
  int checked = 0;
  while (checked < 400) {
    Vec3 a[3], b[3];
    if (!random_pair(rng, a, b)) continue;
    const double d = pd(a, b);
    for (int r = 1; r < 3; ++r) {
      const Vec3 ar[3] = {a[r], a[(r + 1) % 3], a[(r + 2) % 3]};
      const Vec3 br[3] = {b[r], b[(r + 1) % 3], b[(r + 2) % 3]};
      ASSERT_EQ(pd(ar, b), d) << checked << " " << r;
      ASSERT_EQ(pd(a, br), d) << checked << " " << r;
    }
    ++checked;
  }
}

TEST(PenetrationDepth, MatchesNumericSearchAndIsSymmetric) {
  std::mt19937 rng(5);
  int checked = 0;
  while (checked < 25) {
    Vec3 a[3], b[3];
    if (!random_pair(rng, a, b)) continue;
    const double exact = pd(a, b);
    EXPECT_EQ(exact, pd(b, a));
    const double numeric = numeric_pd(a, b, 3000);
    // The numeric value is an upper bound (up to bisection precision) and close to it.
    EXPECT_LE(exact, numeric + 1e-9);
    EXPECT_NEAR(exact, numeric, 5e-3 * std::max(numeric, 1e-3)) << checked;
    ++checked;
  }
}

// The axis of the depth: moving the first triangle by depth * direction brings the two to
// touching along it, so any farther move along it separates them (independent exact test)
// and a slightly shorter one does not; the second triangle moved by -direction likewise;
// the depth with the axis is the depth without it.
TEST(PenetrationDepth, DirectionSeparatesAtTheDepth) {
  std::mt19937 rng(7);
  int checked = 0;
  while (checked < 40) {
    Vec3 a[3], b[3];
    if (!random_pair(rng, a, b)) continue;
    Vec3 d;
    const double depth = lcol::triangle_penetration_depth(a[0], a[1], a[2], b[0], b[1], b[2], &d);
    ASSERT_EQ(depth, pd(a, b));
    ASSERT_GT(depth, 0);
    EXPECT_NEAR(d.norm(), 1, 1e-12);
    auto moved_hits = [&](double t, int which) {
      const Vec3 s = t * depth * d;
      return which == 0 ? lcol::triangles_intersect(a[0] + s, a[1] + s, a[2] + s, b[0], b[1], b[2])
                        : lcol::triangles_intersect(a[0], a[1], a[2], b[0] - s, b[1] - s, b[2] - s);
    };
    for (int which = 0; which < 2; ++which) {
      EXPECT_FALSE(moved_hits(1 + 1e-6, which)) << checked;
      EXPECT_FALSE(moved_hits(2, which)) << checked;
      EXPECT_TRUE(moved_hits(0.5, which)) << checked;  // the overlap along d is still depth / 2 > 0
    }
    ++checked;
  }
  // No penetration: depth 0 and a zero direction.
  const Vec3 p(0, 0, 0), q(1, 0, 0), r(0, 1, 0);
  Vec3 d(1, 1, 1);
  EXPECT_EQ(lcol::triangle_penetration_depth(p, q, r, p + Vec3(0, 0, 2), q + Vec3(0, 0, 2),
                                             r + Vec3(0, 0, 2), &d), 0);
  EXPECT_EQ(d, Vec3::Zero());
}

// Scale: the depth of a scaled pair is the scaled depth, from 1e-150 to 1e150 (the axes'
// squared lengths are products of four coordinates: unscaled they overflow near 1e77 and go
// subnormal near 1e-80, which once gave a depth of 0 for a pair that penetrates), and the
// energy of the detector follows.
TEST(PenetrationDepth, ScalesLinearlyOverTheWholeRange) {
  // A triangle pierced by a vertical one: depth 0.3 * sqrt(2) (the audit's case).
  const Vec3 a[3] = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  const Vec3 b[3] = {Vec3(0.2, 0.2, -1), Vec3(0.2, 0.2, 1), Vec3(1, 1, 0)};
  const double d1 = pd(a, b);
  EXPECT_NEAR(d1, 0.3 * std::sqrt(2.0), 1e-12);
  for (const double s : {1e-150, 1e-100, 1e-82, 1e-80, 1e-6, 1e6, 1e77, 1e80, 1e100, 1e150}) {
    Vec3 as[3], bs[3];
    for (int i = 0; i < 3; ++i) {
      as[i] = s * a[i];
      bs[i] = s * b[i];
    }
    Vec3 d;
    const double ds = lcol::triangle_penetration_depth(as[0], as[1], as[2], bs[0], bs[1], bs[2], &d);
    EXPECT_NEAR(ds / s, d1, 1e-12 * d1) << s;
    EXPECT_NEAR(d.norm(), 1, 1e-12) << s;
  }
  // Powers of two are exact: bit for bit.
  for (const int k : {-900, -300, -70, 70, 300, 900}) {
    Vec3 as[3], bs[3];
    for (int i = 0; i < 3; ++i) {
      as[i] = std::ldexp(1.0, k) * a[i];
      bs[i] = std::ldexp(1.0, k) * b[i];
    }
    EXPECT_EQ(pd(as, bs), std::ldexp(d1, k)) << k;
  }
}
