// Exact geometric predicates on double coordinates.
//
// Each predicate evaluates its determinant in floating point together with a static error
// bound (Shewchuk, "Adaptive Precision Floating-Point Arithmetic and Fast Robust Geometric
// Predicates", 1997, bounds errboundA); only when the sign is not certain is the determinant
// recomputed exactly in rational arithmetic (GMP). The bounds also cover products that
// underflow (an absolute term at the subnormal level), so mixed scales such as 1e-160 next
// to 1 stay exact. The result is always the sign of the exact determinant of the given
// doubles. Inputs must be finite.
#pragma once
#include <cmath>

#include "mesh/mesh.h"

namespace lcol {

namespace detail {
int orient3d_exact(const double* a, const double* b, const double* c, const double* d);
int orient2d_exact(double ax, double ay, double bx, double by, double cx, double cy);
}  // namespace detail

// Sign of ((b-a) x (c-a)) . (d-a): +1 when d lies on the side of plane (a,b,c) that the
// normal (b-a)x(c-a) points to, -1 on the other side, 0 when the four points are coplanar.
inline int orient3d(const double* a, const double* b, const double* c, const double* d) {
  // Shewchuk's orient3d(a,b,c,d) = det[a-d; b-d; c-d] = -(our value).
  const double adx = a[0] - d[0], bdx = b[0] - d[0], cdx = c[0] - d[0];
  const double ady = a[1] - d[1], bdy = b[1] - d[1], cdy = c[1] - d[1];
  const double adz = a[2] - d[2], bdz = b[2] - d[2], cdz = c[2] - d[2];
  const double bdxcdy = bdx * cdy, cdxbdy = cdx * bdy;
  const double cdxady = cdx * ady, adxcdy = adx * cdy;
  const double adxbdy = adx * bdy, bdxady = bdx * ady;
  const double det = adz * (bdxcdy - cdxbdy) + bdz * (cdxady - adxcdy) + cdz * (adxbdy - bdxady);
  const double permanent = (std::fabs(bdxcdy) + std::fabs(cdxbdy)) * std::fabs(adz) +
                           (std::fabs(cdxady) + std::fabs(adxcdy)) * std::fabs(bdz) +
                           (std::fabs(adxbdy) + std::fabs(bdxady)) * std::fabs(cdz);
  constexpr double kErrBoundA = 7.7715611723761027e-16;  // (7 + 56 eps) eps, eps = 2^-53
  // Shewchuk's bound is relative and assumes no underflow. A product that falls below the
  // normal range (mixed scales: coordinates 1e-160 next to 1) errs by up to 2^-1075 in
  // absolute terms, then is multiplied by a z difference: an absolute term bounds that
  // (2^-1072 = 8 x 2^-1075 per unit of |z|, a factor-4 slack over the 2^-1074 it needs).
  // That term is at most 2^-1072 (3 x 2^1024 + 1) < 2^-46, so a |det| above bound + 2^-46
  // (every ordinary configuration in ordinary units) is decided without computing it.
  constexpr double kUnderflow = 0x1p-1072;
  const double bound = kErrBoundA * permanent;
  const double mag = std::fabs(det);
  if (mag > bound + 0x1p-46 ||
      mag > bound + kUnderflow * (std::fabs(adz) + std::fabs(bdz) + std::fabs(cdz) + 1.0))
    return det > 0 ? -1 : 1;
  return detail::orient3d_exact(a, b, c, d);
}
inline int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return orient3d(a.data(), b.data(), c.data(), d.data());
}

// Sign of (b-a) x (c-a) in 2D: +1 counter-clockwise, -1 clockwise, 0 collinear.
inline int orient2d(double ax, double ay, double bx, double by, double cx, double cy) {
  const double detleft = (ax - cx) * (by - cy);
  const double detright = (ay - cy) * (bx - cx);
  const double det = detleft - detright;
  const double detsum = std::fabs(detleft) + std::fabs(detright);
  constexpr double kErrBoundA = 3.3306690738754706e-16;  // (3 + 16 eps) eps
  // Plus the absolute error of two products that underflow (see orient3d).
  const double bound = kErrBoundA * detsum + 0x1p-1072;
  if (det > bound) return 1;
  if (-det > bound) return -1;
  return detail::orient2d_exact(ax, ay, bx, by, cx, cy);
}

// Are a, b, c collinear (or repeated)? Exact: collinear in all three coordinate projections.
inline bool collinear(const Vec3& a, const Vec3& b, const Vec3& c) {
  return orient2d(a[0], a[1], b[0], b[1], c[0], c[1]) == 0 &&
         orient2d(a[1], a[2], b[1], b[2], c[1], c[2]) == 0 &&
         orient2d(a[2], a[0], b[2], b[0], c[2], c[0]) == 0;
}

// Number of predicate calls that needed the exact fallback since program start.
long long exact_fallback_count();

}  // namespace lcol
