// Exact triangle-triangle and segment-triangle tests.
//
// Non-degenerate, non-coplanar triangles use the Guigue-Devillers algorithm ("Fast and
// robust triangle-triangle overlap test using orientation predicates", JGT 2003), which
// needs only orient3d signs; with exact signs it is exact, and `<= 0` comparisons make the
// closed-set semantics (touching counts). Coplanar triangles are decided in the coordinate
// plane where the projection is injective (exact, since dropping a coordinate is exact).
// Degenerate triangles are replaced by their three edges.
#include "collision/tri_tri.h"

#include <algorithm>

#include "collision/predicates.h"

namespace lcol {
namespace {

using P = const Vec3&;

// ----- 2D helpers (points given as (x, y) pairs after dropping one coordinate) -----
struct P2 {
  double x, y;
};

inline int o2(const P2& a, const P2& b, const P2& c) { return orient2d(a.x, a.y, b.x, b.y, c.x, c.y); }

// c collinear with a-b: is it inside the closed box of a-b (hence on the segment)?
inline bool on_segment_collinear(const P2& a, const P2& b, const P2& c) {
  return std::min(a.x, b.x) <= c.x && c.x <= std::max(a.x, b.x) && std::min(a.y, b.y) <= c.y &&
         c.y <= std::max(a.y, b.y);
}

bool segments_intersect_2d(const P2& a, const P2& b, const P2& c, const P2& d) {
  const int d1 = o2(a, b, c), d2 = o2(a, b, d), d3 = o2(c, d, a), d4 = o2(c, d, b);
  if (d1 * d2 < 0 && d3 * d4 < 0) return true;
  if (d1 == 0 && on_segment_collinear(a, b, c)) return true;
  if (d2 == 0 && on_segment_collinear(a, b, d)) return true;
  if (d3 == 0 && on_segment_collinear(c, d, a)) return true;
  if (d4 == 0 && on_segment_collinear(c, d, b)) return true;
  return false;
}

// Closed point-in-triangle for a non-degenerate 2D triangle (either orientation).
bool point_in_triangle_2d(const P2& p, const P2& a, const P2& b, const P2& c) {
  const int s = o2(a, b, c);
  const int s1 = o2(a, b, p), s2 = o2(b, c, p), s3 = o2(c, a, p);
  return s1 * s >= 0 && s2 * s >= 0 && s3 * s >= 0;
}

// Drop coordinate `axis`.
inline P2 drop(const Vec3& v, int axis) {
  switch (axis) {
    case 0: return {v[1], v[2]};
    case 1: return {v[2], v[0]};
    default: return {v[0], v[1]};
  }
}

// A coordinate to drop so that triangle (p,q,r) projects with non-zero area, or -1 when the
// triangle is degenerate (collinear or repeated corners). The normal's components are exactly
// the three projected areas, so a non-degenerate triangle always has one.
int projection_axis(P p, P q, P r) {
  for (int axis = 2; axis >= 0; --axis) {
    const P2 a = drop(p, axis), b = drop(q, axis), c = drop(r, axis);
    if (o2(a, b, c) != 0) return axis;
  }
  return -1;
}

// Both triangles lie in one plane, t1 non-degenerate with projection axis `axis`.
bool coplanar_triangles_intersect(P p1, P q1, P r1, P p2, P q2, P r2, int axis) {
  const P2 a[3] = {drop(p1, axis), drop(q1, axis), drop(r1, axis)};
  const P2 b[3] = {drop(p2, axis), drop(q2, axis), drop(r2, axis)};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      if (segments_intersect_2d(a[i], a[(i + 1) % 3], b[j], b[(j + 1) % 3])) return true;
  // No boundary crossing: one contains the other, or they are disjoint.
  if (point_in_triangle_2d(b[0], a[0], a[1], a[2])) return true;
  // t2 may be degenerate in this projection only if degenerate in 3D, which the caller
  // excludes; still guard the orientation test.
  if (o2(b[0], b[1], b[2]) != 0 && point_in_triangle_2d(a[0], b[0], b[1], b[2])) return true;
  return false;
}

// Collinear 3D points: is c on the closed segment [a, b]?
bool on_segment_collinear_3d(P a, P b, P c) {
  for (int i = 0; i < 3; ++i)
    if (c[i] < std::min(a[i], b[i]) || c[i] > std::max(a[i], b[i])) return false;
  return true;
}

// Closed segments [a,b] and [c,d] in 3D.
bool segments_intersect_3d(P a, P b, P c, P d) {
  if (orient3d(a, b, c, d) != 0) return false;  // skew lines never meet
  // Coplanar: find a projection injective on a plane containing both.
  int axis = projection_axis(a, b, c);
  if (axis < 0) axis = projection_axis(a, b, d);
  if (axis < 0) axis = projection_axis(c, d, a);
  if (axis < 0) axis = projection_axis(c, d, b);
  if (axis >= 0) return segments_intersect_2d(drop(a, axis), drop(b, axis), drop(c, axis), drop(d, axis));
  // All four points collinear (or coincident): 1D overlap along the line.
  if (a == b) return c == d ? a == c : on_segment_collinear_3d(c, d, a);
  if (c == d) return on_segment_collinear_3d(a, b, c);
  return on_segment_collinear_3d(a, b, c) || on_segment_collinear_3d(a, b, d) ||
         on_segment_collinear_3d(c, d, a) || on_segment_collinear_3d(c, d, b);
}

// Segment against a degenerate triangle (a segment or a point): against its three edges.
bool segment_degenerate_triangle(P a, P b, P p, P q, P r) {
  return segments_intersect_3d(a, b, p, q) || segments_intersect_3d(a, b, q, r) ||
         segments_intersect_3d(a, b, r, p);
}

// ----- Guigue-Devillers, non-coplanar, both triangles non-degenerate -----
// After the canonical permutations, p1 is alone on one side of plane 2 and p2 alone on one
// side of plane 1; the triangles intersect iff the two intervals on the planes' common line
// overlap, which two orientation signs decide.
inline bool check_min_max(P p1, P q1, P r1, P p2, P q2, P r2) {
  if (orient3d(q1, p2, p1, q2) > 0) return false;
  if (orient3d(p1, p2, r1, r2) > 0) return false;
  return true;
}

bool tri_tri_3d(P p1, P q1, P r1, P p2, P q2, P r2, int dp2, int dq2, int dr2) {
  if (dp2 > 0) {
    if (dq2 > 0) return check_min_max(p1, r1, q1, r2, p2, q2);
    if (dr2 > 0) return check_min_max(p1, r1, q1, q2, r2, p2);
    return check_min_max(p1, q1, r1, p2, q2, r2);
  }
  if (dp2 < 0) {
    if (dq2 < 0) return check_min_max(p1, q1, r1, r2, p2, q2);
    if (dr2 < 0) return check_min_max(p1, q1, r1, q2, r2, p2);
    return check_min_max(p1, r1, q1, p2, q2, r2);
  }
  if (dq2 < 0) {
    if (dr2 >= 0) return check_min_max(p1, r1, q1, q2, r2, p2);
    return check_min_max(p1, q1, r1, p2, q2, r2);
  }
  if (dq2 > 0) {
    if (dr2 > 0) return check_min_max(p1, r1, q1, p2, q2, r2);
    return check_min_max(p1, q1, r1, q2, r2, p2);
  }
  if (dr2 > 0) return check_min_max(p1, q1, r1, r2, p2, q2);
  // dr2 < 0 here (all three zero is the coplanar case, handled by the caller).
  return check_min_max(p1, r1, q1, r2, p2, q2);
}

}  // namespace

bool segment_triangle_intersect(P a, P b, P p, P q, P r) {
  const int axis = projection_axis(p, q, r);
  if (axis < 0) return segment_degenerate_triangle(a, b, p, q, r);
  const int sa = orient3d(p, q, r, a), sb = orient3d(p, q, r, b);
  if (sa * sb > 0) return false;
  if (sa == 0 && sb == 0) {
    // Segment in the triangle's plane.
    const P2 A = drop(a, axis), B = drop(b, axis);
    const P2 T[3] = {drop(p, axis), drop(q, axis), drop(r, axis)};
    if (point_in_triangle_2d(A, T[0], T[1], T[2])) return true;
    for (int j = 0; j < 3; ++j)
      if (segments_intersect_2d(A, B, T[j], T[(j + 1) % 3])) return true;
    return false;
  }
  // The line ab meets the plane in one point of the closed segment; its barycentric
  // coordinates are proportional to these three signed volumes.
  const int s1 = orient3d(a, b, p, q), s2 = orient3d(a, b, q, r), s3 = orient3d(a, b, r, p);
  const bool has_pos = s1 > 0 || s2 > 0 || s3 > 0;
  const bool has_neg = s1 < 0 || s2 < 0 || s3 < 0;
  return !(has_pos && has_neg);
}

bool triangles_intersect(P p1, P q1, P r1, P p2, P q2, P r2) {
  const int dp1 = orient3d(p2, q2, r2, p1), dq1 = orient3d(p2, q2, r2, q1),
            dr1 = orient3d(p2, q2, r2, r1);
  if (dp1 * dq1 > 0 && dp1 * dr1 > 0) return false;
  const int dp2 = orient3d(p1, q1, r1, p2), dq2 = orient3d(p1, q1, r1, q2),
            dr2 = orient3d(p1, q1, r1, r2);
  if (dp2 * dq2 > 0 && dp2 * dr2 > 0) return false;

  const bool all1_zero = dp1 == 0 && dq1 == 0 && dr1 == 0;  // t1 in plane 2 (or t2 degenerate)
  const bool all2_zero = dp2 == 0 && dq2 == 0 && dr2 == 0;
  if (all1_zero || all2_zero) {
    const int axis1 = projection_axis(p1, q1, r1);
    const int axis2 = projection_axis(p2, q2, r2);
    if (axis1 < 0 || axis2 < 0) {
      // A degenerate triangle is the union of its edges.
      if (axis1 < 0)
        return segment_triangle_intersect(p1, q1, p2, q2, r2) ||
               segment_triangle_intersect(q1, r1, p2, q2, r2) ||
               segment_triangle_intersect(r1, p1, p2, q2, r2);
      return segment_triangle_intersect(p2, q2, p1, q1, r1) ||
             segment_triangle_intersect(q2, r2, p1, q1, r1) ||
             segment_triangle_intersect(r2, p2, p1, q1, r1);
    }
    // Both non-degenerate and one lies in the other's plane: the planes coincide.
    return coplanar_triangles_intersect(p1, q1, r1, p2, q2, r2, axis1);
  }
  // Non-coplanar: a triangle with all-zero signs would be degenerate, so both are proper.
  if (dp1 > 0) {
    if (dq1 > 0) return tri_tri_3d(r1, p1, q1, p2, r2, q2, dp2, dr2, dq2);
    if (dr1 > 0) return tri_tri_3d(q1, r1, p1, p2, r2, q2, dp2, dr2, dq2);
    return tri_tri_3d(p1, q1, r1, p2, q2, r2, dp2, dq2, dr2);
  }
  if (dp1 < 0) {
    if (dq1 < 0) return tri_tri_3d(r1, p1, q1, p2, q2, r2, dp2, dq2, dr2);
    if (dr1 < 0) return tri_tri_3d(q1, r1, p1, p2, q2, r2, dp2, dq2, dr2);
    return tri_tri_3d(p1, q1, r1, p2, r2, q2, dp2, dr2, dq2);
  }
  if (dq1 < 0) {
    if (dr1 >= 0) return tri_tri_3d(q1, r1, p1, p2, r2, q2, dp2, dr2, dq2);
    return tri_tri_3d(p1, q1, r1, p2, q2, r2, dp2, dq2, dr2);
  }
  if (dq1 > 0) {
    if (dr1 > 0) return tri_tri_3d(p1, q1, r1, p2, r2, q2, dp2, dr2, dq2);
    return tri_tri_3d(q1, r1, p1, p2, q2, r2, dp2, dq2, dr2);
  }
  if (dr1 > 0) return tri_tri_3d(r1, p1, q1, p2, q2, r2, dp2, dq2, dr2);
  return tri_tri_3d(r1, p1, q1, p2, r2, q2, dp2, dr2, dq2);
}

namespace {

// x != v lies in the plane of the non-degenerate triangle (v, a, b) and in its closed angle at
// v: the segment [v, x] then holds points of the triangle other than v (and only then).
bool enters_angle(P v, P a, P b, P x) {
  if (x == v || orient3d(v, a, b, x) != 0) return false;
  const int axis = projection_axis(v, a, b);
  const P2 V = drop(v, axis), A = drop(a, axis), B = drop(b, axis), X = drop(x, axis);
  const int s = o2(V, A, B);
  return o2(V, A, X) * s >= 0 && o2(V, B, X) * s <= 0;
}

// x, y != v, with v, x, y collinear and x - v, y - v pointing the same way (exact: collinear
// in every coordinate projection, and every coordinate difference of the same sign).
bool same_ray(P v, P x, P y) {
  if (x == v || y == v || !collinear(v, x, y)) return false;
  for (int k = 0; k < 3; ++k)
    if ((x[k] > v[k]) != (y[k] > v[k]) || (x[k] < v[k]) != (y[k] < v[k])) return false;
  return true;
}

}  // namespace

bool share_vertex_triangles_intersect_elsewhere(P v, P a1, P b1, P a2, P b2) {
  const bool flat1 = projection_axis(v, a1, b1) < 0, flat2 = projection_axis(v, a2, b2) < 0;
  if (!flat1 && !flat2) {
    // The intersection is convex and contains v; if it holds another point, its point
    // farthest from v lies on an opposite edge of one triangle (see the derivation in the
    // docs), so testing the two opposite edges against the other triangle is exact.
    return segment_triangle_intersect(a1, b1, v, a2, b2) ||
           segment_triangle_intersect(a2, b2, v, a1, b1);
  }
  // A degenerate triangle through v is the union of the segments [v, a] and [v, b] (v may
  // lie inside its long edge, which the opposite-edge test would take for a fold-over).
  if (flat1 && flat2)
    return same_ray(v, a1, a2) || same_ray(v, a1, b2) || same_ray(v, b1, a2) || same_ray(v, b1, b2);
  if (flat1) return enters_angle(v, a2, b2, a1) || enters_angle(v, a2, b2, b1);
  return enters_angle(v, a1, b1, a2) || enters_angle(v, a1, b1, b2);
}

bool share_edge_triangles_intersect_elsewhere(P u, P w, P c1, P c2) {
  if (orient3d(u, w, c1, c2) != 0) return false;  // non-coplanar: they meet only in uw
  const int axis = projection_axis(u, w, c1);
  if (axis < 0) return false;  // degenerate t1: it is the segment uw itself
  const P2 U = drop(u, axis), W = drop(w, axis), C1 = drop(c1, axis), C2 = drop(c2, axis);
  // Same side of the shared edge (or c2 on its line, i.e. t2 degenerate, overlapping uw only
  // when c2 is outside [u, w]... treated as folding when on the same line beyond the edge).
  const int s1 = o2(U, W, C1), s2 = o2(U, W, C2);
  return s1 * s2 > 0;
}

}  // namespace lcol
