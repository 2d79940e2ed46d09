#include "collision/penetration.h"

#include "collision/predicates.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lcol {

double triangle_penetration_depth(const Vec3& p1, const Vec3& q1, const Vec3& r1,
                                  const Vec3& p2, const Vec3& q2, const Vec3& r2) {
  return triangle_penetration_depth(p1, q1, r1, p2, q2, r2, nullptr);
}

namespace {

double depth_unscaled(const Vec3& p1, const Vec3& q1, const Vec3& r1, const Vec3& p2,
                      const Vec3& q2, const Vec3& r2, Vec3* direction) {
  const Vec3 e1[3] = {q1 - p1, r1 - q1, p1 - r1};
  const Vec3 e2[3] = {q2 - p2, r2 - q2, p2 - r2};
  double best = std::numeric_limits<double>::infinity();
  Vec3 best_dir = Vec3::Zero();
  // Overlap of the projections on axis u (not necessarily unit): the smaller of the two
  // push-out distances, divided by |u|.
  auto overlap = [&](const Vec3& u, double scale) {
    const double n2 = u.squaredNorm();
    if (!(n2 > 1e-24 * scale * scale)) return;  // degenerate axis (parallel edges, slivers)
    const double a0 = u.dot(p1), a1 = u.dot(q1), a2 = u.dot(r1);
    const double b0 = u.dot(p2), b1 = u.dot(q2), b2 = u.dot(r2);
    const double amin = std::min({a0, a1, a2}), amax = std::max({a0, a1, a2});
    const double bmin = std::min({b0, b1, b2}), bmax = std::max({b0, b1, b2});
    const double len = std::sqrt(n2);
    // amax - bmin: the first triangle's push-out towards -u; bmax - amin: towards +u.
    const bool down = amax - bmin < bmax - amin;
    const double d = (down ? amax - bmin : bmax - amin) / len;
    if (d < best) {
      best = d;
      if (direction) best_dir = (down ? -1.0 : 1.0) / len * u;
    }
  };
  // Face normals from the two shortest edges (those meeting opposite the longest): the two
  // long edges of a needle or of a triangle mixing scales (a corner at 1e150 beside two
  // near 1) are nearly parallel and their cross product is mostly rounding.
  auto face_axis = [&](const Vec3* e) {
    const double l[3] = {e[0].squaredNorm(), e[1].squaredNorm(), e[2].squaredNorm()};
    const int longest = l[0] >= l[1] ? (l[0] >= l[2] ? 0 : 2) : (l[1] >= l[2] ? 1 : 2);
    const Vec3& a = e[(longest + 1) % 3];
    const Vec3& b = e[(longest + 2) % 3];
    overlap(a.cross(b), a.norm() * b.norm());
  };
  face_axis(e1);
  face_axis(e2);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) overlap(e1[i].cross(e2[j]), e1[i].norm() * e2[j].norm());
  if (direction) direction->setZero();
  if (!std::isfinite(best)) return 0.0;  // every axis degenerate: no volume to penetrate
  if (!(best > 0)) return 0.0;
  if (direction) *direction = best_dir;
  return best;
}

}  // namespace

// True when the corners x, y, z lie in one closed half-space of the plane of the
// non-degenerate triangle (p, q, r) (exact signs): the two triangles then touch at most, and
// their depth along that plane's normal is exactly 0. False for a degenerate (p, q, r).
bool on_one_side(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& x, const Vec3& y,
                 const Vec3& z) {
  if (collinear(p, q, r)) return false;
  const int a = orient3d(p, q, r, x), b = orient3d(p, q, r, y), c = orient3d(p, q, r, z);
  return !((a > 0 || b > 0 || c > 0) && (a < 0 || b < 0 || c < 0));
}

double triangle_penetration_depth(const Vec3& p1, const Vec3& q1, const Vec3& r1,
                                  const Vec3& p2, const Vec3& q2, const Vec3& r2, Vec3* direction) {
  // Touching or coplanar pairs (one triangle on one closed side of the other's plane): 0
  // exactly, not the rounding that the floating-point overlaps would leave.
  if (on_one_side(p1, q1, r1, p2, q2, r2) || on_one_side(p2, q2, r2, p1, q1, r1)) {
    if (direction) direction->setZero();
    return 0.0;
  }
  // The axes are cross products of edges and their squared lengths products of four
  // coordinates: at extreme scales (|x| ~ 1e77, or 1e-80) those overflow or go subnormal.
  // Scaling by a power of two near 1 / max |x| is exact, so the depth is computed on
  // coordinates of order 1 and scaled back, bit for bit what the unscaled arithmetic gives
  // wherever that does not overflow or underflow.
  const double m = std::max({p1.cwiseAbs().maxCoeff(), q1.cwiseAbs().maxCoeff(),
                             r1.cwiseAbs().maxCoeff(), p2.cwiseAbs().maxCoeff(),
                             q2.cwiseAbs().maxCoeff(), r2.cwiseAbs().maxCoeff()});
  if (!(m > 0) || !std::isfinite(m)) {
    if (direction) direction->setZero();
    return 0.0;  // all at the origin (no volume), or not finite (rejected upstream)
  }
  const int e = std::ilogb(m);
  if (e > -64 && e < 64)  // no overflow or underflow possible: as is
    return depth_unscaled(p1, q1, r1, p2, q2, r2, direction);
  const double s = std::ldexp(1.0, -e);
  const double d = depth_unscaled(s * p1, s * q1, s * r1, s * p2, s * q2, s * r2, direction);
  return std::ldexp(d, e);
}

}  // namespace lcol
