// Exact triangle tests against CGAL's exact kernel (an independent implementation).
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/intersections.h>
#include <gtest/gtest.h>

#include <random>

#include "collision/predicates.h"
#include "collision/tri_tri.h"

using K = CGAL::Exact_predicates_exact_constructions_kernel;
using lcol::Vec3;

namespace {

K::Point_3 cg(const Vec3& v) { return K::Point_3(v[0], v[1], v[2]); }

bool cgal_tri_tri(const Vec3* a, const Vec3* b) {
  K::Triangle_3 t1(cg(a[0]), cg(a[1]), cg(a[2])), t2(cg(b[0]), cg(b[1]), cg(b[2]));
  if (t1.is_degenerate() || t2.is_degenerate()) return false;  // caller skips these
  return CGAL::do_intersect(t1, t2);
}

// Random triangles on a tiny integer grid: many coplanar, collinear, touching cases.
void grid_triangle(std::mt19937& rng, int n, Vec3* t) {
  std::uniform_int_distribution<int> d(0, n);
  for (int i = 0; i < 3; ++i) t[i] = Vec3(d(rng), d(rng), d(rng));
}

bool degenerate(const Vec3* t) { return (t[1] - t[0]).cross(t[2] - t[0]).squaredNorm() == 0; }

}  // namespace

TEST(TriTri, AgreesWithCgalOnDegenerateGridConfigurations) {
  std::mt19937 rng(12345);
  int tested = 0, hits = 0, coplanar = 0;
  for (int it = 0; it < 60000; ++it) {
    Vec3 a[3], b[3];
    grid_triangle(rng, 2, a);
    grid_triangle(rng, 2, b);
    if (degenerate(a) || degenerate(b)) continue;
    const bool expect = cgal_tri_tri(a, b);
    const bool got = lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2]);
    ASSERT_EQ(got, expect) << "a=" << a[0].transpose() << " | " << a[1].transpose() << " | "
                           << a[2].transpose() << "  b=" << b[0].transpose() << " | "
                           << b[1].transpose() << " | " << b[2].transpose();
    // Symmetric in the arguments and in the vertex order.
    ASSERT_EQ(got, lcol::triangles_intersect(b[0], b[1], b[2], a[0], a[1], a[2]));
    ASSERT_EQ(got, lcol::triangles_intersect(a[1], a[2], a[0], b[2], b[1], b[0]));
    ++tested;
    hits += got;
    coplanar += lcol::orient3d(a[0], a[1], a[2], b[0]) == 0 &&
                lcol::orient3d(a[0], a[1], a[2], b[1]) == 0 &&
                lcol::orient3d(a[0], a[1], a[2], b[2]) == 0;
  }
  EXPECT_GT(tested, 20000);
  EXPECT_GT(hits, tested / 10);  // the generator really produces both outcomes
  EXPECT_LT(hits, tested);
  EXPECT_GT(coplanar, 500);
}

TEST(TriTri, AgreesWithCgalOnRandomAndNearlyDegenerateTriangles) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  std::uniform_real_distribution<double> tiny(-1e-15, 1e-15);
  int hits = 0;
  for (int it = 0; it < 40000; ++it) {
    Vec3 a[3], b[3];
    for (auto& v : a) v = Vec3(u(rng), u(rng), u(rng));
    for (auto& v : b) v = Vec3(u(rng), u(rng), u(rng)) * 0.7;
    if (it % 4 == 1) {  // b nearly in the plane of a
      const Vec3 n = (a[1] - a[0]).cross(a[2] - a[0]).normalized();
      for (auto& v : b) v -= n * (n.dot(v - a[0])) - Vec3(tiny(rng), tiny(rng), tiny(rng));
    } else if (it % 4 == 2) {  // b's vertex exactly at a's vertex shifted by a tiny amount
      b[0] = a[0] + Vec3(tiny(rng), tiny(rng), tiny(rng));
    } else if (it % 4 == 3) {  // sliver
      a[2] = a[0] + (a[1] - a[0]) * 0.5 + Vec3(tiny(rng), tiny(rng), tiny(rng)) * 1e3;
    }
    if (degenerate(a) || degenerate(b)) continue;
    const bool expect = cgal_tri_tri(a, b);
    ASSERT_EQ(lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2]), expect) << it;
    hits += expect;
  }
  EXPECT_GT(hits, 1000);
}

TEST(TriTri, DegenerateTrianglesAreTheirEdges) {
  // A segment-like triangle piercing a proper one, and one lying beside it.
  const Vec3 p(0, 0, 0), q(1, 0, 0), r(0, 1, 0);
  EXPECT_TRUE(lcol::triangles_intersect(p, q, r, Vec3(0.2, 0.2, -1), Vec3(0.2, 0.2, 1),
                                        Vec3(0.2, 0.2, 0.5)));
  EXPECT_FALSE(lcol::triangles_intersect(p, q, r, Vec3(2, 2, -1), Vec3(2, 2, 1),
                                         Vec3(2, 2, 0.5)));
  // A point on the triangle's edge.
  EXPECT_TRUE(lcol::triangles_intersect(p, q, r, Vec3(0.5, 0, 0), Vec3(0.5, 0, 0),
                                        Vec3(0.5, 0, 0)));
  // Two collinear segments overlapping / disjoint.
  EXPECT_TRUE(lcol::triangles_intersect(Vec3(0, 0, 0), Vec3(1, 1, 1), Vec3(2, 2, 2),
                                        Vec3(1.5, 1.5, 1.5), Vec3(3, 3, 3), Vec3(4, 4, 4)));
  EXPECT_FALSE(lcol::triangles_intersect(Vec3(0, 0, 0), Vec3(1, 1, 1), Vec3(2, 2, 2),
                                         Vec3(2.5, 2.5, 2.5), Vec3(3, 3, 3), Vec3(4, 4, 4)));
}

TEST(SegmentTriangle, AgreesWithCgal) {
  std::mt19937 rng(99);
  int hits = 0;
  for (int it = 0; it < 40000; ++it) {
    Vec3 t[3], s[3];
    grid_triangle(rng, 2, t);
    grid_triangle(rng, 2, s);
    if (degenerate(t) || s[0] == s[1]) continue;
    K::Triangle_3 T(cg(t[0]), cg(t[1]), cg(t[2]));
    K::Segment_3 S(cg(s[0]), cg(s[1]));
    const bool expect = CGAL::do_intersect(S, T);
    ASSERT_EQ(lcol::segment_triangle_intersect(s[0], s[1], t[0], t[1], t[2]), expect)
        << s[0].transpose() << " - " << s[1].transpose();
    hits += expect;
  }
  EXPECT_GT(hits, 1000);
}

// Triangles sharing one corner or one edge: "intersect elsewhere" exactly when CGAL's
// intersection is more than the shared point or segment.
TEST(AdjacentTriangles, AgreesWithCgalIntersection) {
  std::mt19937 rng(2024);
  int vertex_hits = 0, edge_hits = 0, vertex_cases = 0, edge_cases = 0;
  for (int it = 0; it < 30000; ++it) {
    Vec3 a[3], b[3];
    grid_triangle(rng, 2, a);
    grid_triangle(rng, 2, b);
    const bool share_edge = it % 2;
    b[0] = a[0];
    if (share_edge) b[1] = a[1];
    if (degenerate(a) || degenerate(b)) continue;
    // Skip accidental extra shared corners.
    int same = 0;
    for (auto& x : a)
      for (auto& y : b) same += x == y;
    if (same != (share_edge ? 2 : 1)) continue;
    K::Triangle_3 t1(cg(a[0]), cg(a[1]), cg(a[2])), t2(cg(b[0]), cg(b[1]), cg(b[2]));
    const auto inter = CGAL::intersection(t1, t2);
    ASSERT_TRUE(bool(inter));
    bool more;
    if (const K::Point_3* pt = boost::get<K::Point_3>(&*inter)) {
      more = *pt != cg(a[0]);
      EXPECT_FALSE(more);
    } else if (const K::Segment_3* sg = boost::get<K::Segment_3>(&*inter)) {
      more = !share_edge || !(*sg == K::Segment_3(cg(a[0]), cg(a[1])) ||
                              *sg == K::Segment_3(cg(a[1]), cg(a[0])));
    } else {
      more = true;  // triangle or polygon
    }
    bool got;
    if (share_edge) {
      got = lcol::share_edge_triangles_intersect_elsewhere(a[0], a[1], a[2], b[2]);
      ++edge_cases;
      edge_hits += got;
    } else {
      got = lcol::share_vertex_triangles_intersect_elsewhere(a[0], a[1], a[2], b[1], b[2]);
      ++vertex_cases;
      vertex_hits += got;
    }
    ASSERT_EQ(got, more) << "case " << it << " a=" << a[0].transpose() << " | "
                         << a[1].transpose() << " | " << a[2].transpose()
                         << "  b=" << b[0].transpose() << " | " << b[1].transpose() << " | "
                         << b[2].transpose();
  }
  EXPECT_GT(vertex_hits, 100);
  EXPECT_GT(edge_hits, 50);
  EXPECT_GT(vertex_cases - vertex_hits, 100);
  EXPECT_GT(edge_cases - edge_hits, 100);
}

TEST(Predicates, ExactFallbackDecidesNearlyCoplanarPoints) {
  // Points on a line through large coordinates: the float filter cannot decide.
  const Vec3 a(1e8, 1e8, 1e8), b(1e8 + 1, 1e8 + 1, 1e8 + 1), c(1e8 + 2, 1e8 + 2, 1e8);
  const Vec3 d = a + (b - a) * 0.5 + (c - a) * 0.25;  // exactly representable: coplanar
  const long long before = lcol::exact_fallback_count();
  EXPECT_EQ(lcol::orient3d(a, b, c, d), 0);
  EXPECT_GT(lcol::exact_fallback_count(), before);
  EXPECT_EQ(lcol::orient3d(a, b, c, d + Vec3(0, 0, std::ldexp(1.0, -20))),
            -lcol::orient3d(a, b, c, d - Vec3(0, 0, std::ldexp(1.0, -20))));
  EXPECT_EQ(lcol::orient2d(0, 0, 1, 1, 2, 2), 0);
  EXPECT_EQ(lcol::orient2d(0, 0, 1, 0, 0, 1), 1);
  EXPECT_EQ(lcol::orient2d(0, 0, 0, 1, 1, 0), -1);
}

// Mixed scales: corners of order 1 beside corners of order 2^-540 (about 3.6e-163), where
// products of two small differences fall below the normal range. The filter's bound once
// assumed no underflow and answered with a wrong sign (the audit's pair, missed, and pairs
// reported that do not touch). Every filtered sign must equal the exact one, and every
// triangle test CGAL's.
TEST(TriTri, MixedScalesWithUnderflowStayExact) {
  std::mt19937 rng(777);
  std::uniform_int_distribution<int> d(-2, 2), pick(0, 2);
  const double tiny = std::ldexp(1.0, -540);
  auto corner = [&] {
    const double s = pick(rng) == 0 ? 1.0 : tiny;
    const double f[3] = {1.0, 1.5, 3.0};
    return Vec3(d(rng) * s * f[pick(rng)], d(rng) * s * f[pick(rng)], d(rng) * s * f[pick(rng)]);
  };
  int signs = 0, tested = 0, hits = 0;
  for (int it = 0; it < 20000; ++it) {
    Vec3 a[3], b[3];
    for (int i = 0; i < 3; ++i) a[i] = corner(), b[i] = corner();
    for (int k = 0; k < 3; ++k) {
      const int fast = lcol::orient3d(a[0], a[1], a[2], b[k]);
      const int exact = lcol::detail::orient3d_exact(a[0].data(), a[1].data(), a[2].data(), b[k].data());
      ASSERT_EQ(fast, exact) << a[0].transpose() << " | " << a[1].transpose() << " | "
                             << a[2].transpose() << " | " << b[k].transpose();
      signs += fast != 0;
    }
    if (degenerate(a) || degenerate(b)) continue;
    const bool got = lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2]);
    ASSERT_EQ(got, cgal_tri_tri(a, b)) << it;
    ++tested;
    hits += got;
  }
  EXPECT_GT(signs, 10000);
  EXPECT_GT(tested, 5000);
  EXPECT_GT(hits, 100);
  // The audit's pair: a crossing near the origin at the 1e-163 scale.
  const double t = 5.556896873712694e-163, h = 2.778448436856347e-163, w = 8.33534531056904e-163;
  const Vec3 a[3] = {Vec3(1, -2, 3), Vec3(-t, t, -t), Vec3(-3, 0, -6)};
  const Vec3 b[3] = {Vec3(-h, -w, w), Vec3(0, t, h), Vec3(-2, 6, -1.5)};
  EXPECT_TRUE(cgal_tri_tri(a, b));
  EXPECT_TRUE(lcol::triangles_intersect(a[0], a[1], a[2], b[0], b[1], b[2]));
}

// Zero-area triangles sharing one corner: CGAL takes them as the segment between their
// extreme corners (or the point), and "elsewhere" means an intersection other than the
// shared point. A collinear triangle whose long edge passes through v was counted as a
// fold-over (the audit's case: 19 of 80 meshes of its shared-vertex family).
TEST(AdjacentTriangles, DegenerateTrianglesSharingACornerAgreeWithCgal) {
  std::mt19937 rng(4242);
  std::uniform_int_distribution<int> pick(0, 4);
  int flat_cases = 0, hits = 0, misses = 0;
  auto as_segment = [](const Vec3* t) {
    int bi = 0, bj = 1;
    K::FT best = -1;
    for (int i = 0; i < 3; ++i)
      for (int j = i + 1; j < 3; ++j) {
        const K::FT d = CGAL::squared_distance(cg(t[i]), cg(t[j]));
        if (d > best) best = d, bi = i, bj = j;
      }
    return K::Segment_3(cg(t[bi]), cg(t[bj]));
  };
  for (int it = 0; it < 40000; ++it) {
    Vec3 a[3], b[3];
    grid_triangle(rng, 2, a);
    grid_triangle(rng, 2, b);
    b[0] = a[0];
    // Make one or both collinear through a[0] often: a corner moved onto the line of the
    // other two (midpoints of grid points are exact).
    if (pick(rng) < 3) b[2] = 0.5 * (b[0] + b[1]) + (pick(rng) < 2 ? Vec3::Zero() : Vec3(b[1] - b[0]));
    if (pick(rng) < 1) a[2] = 2.0 * a[1] - a[0];
    const bool fa = degenerate(a), fb = degenerate(b);
    if (!fa && !fb) continue;
    int same = 0;
    for (auto& x : a)
      for (auto& y : b) same += x == y;
    if (same != 1) continue;  // exactly the shared corner (no repeated positions)
    bool more = false;
    auto judge = [&](const auto& inter) {
      if (!inter) return;  // cannot happen: both contain v
      if (const K::Point_3* pt = boost::get<K::Point_3>(&*inter)) more = *pt != cg(a[0]);
      else more = true;
    };
    const K::Segment_3 sa = as_segment(a), sb = as_segment(b);
    if (fa && fb) judge(CGAL::intersection(sa, sb));
    else if (fa) judge(CGAL::intersection(sa, K::Triangle_3(cg(b[0]), cg(b[1]), cg(b[2]))));
    else judge(CGAL::intersection(K::Triangle_3(cg(a[0]), cg(a[1]), cg(a[2])), sb));
    const bool got = lcol::share_vertex_triangles_intersect_elsewhere(a[0], a[1], a[2], b[1], b[2]);
    ASSERT_EQ(got, more) << "case " << it << " a=" << a[0].transpose() << " | " << a[1].transpose()
                         << " | " << a[2].transpose() << "  b=" << b[0].transpose() << " | "
                         << b[1].transpose() << " | " << b[2].transpose();
    ++flat_cases;
    (got ? hits : misses) += 1;
  }
  EXPECT_GT(flat_cases, 3000);
  EXPECT_GT(hits, 300);
  EXPECT_GT(misses, 300);
}
