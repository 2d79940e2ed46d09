#include "collision/penetration.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace lcol {

double triangle_penetration_depth(const Vec3& p1, const Vec3& q1, const Vec3& r1,
                                  const Vec3& p2, const Vec3& q2, const Vec3& r2) {
  const Vec3 e1[3] = {q1 - p1, r1 - q1, p1 - r1};
  const Vec3 e2[3] = {q2 - p2, r2 - q2, p2 - r2};
  double best = std::numeric_limits<double>::infinity();
  // Overlap of the projections on axis u (not necessarily unit): the smaller of the two
  // push-out distances, divided by |u|.
  auto overlap = [&](const Vec3& u, double scale) {
    const double n2 = u.squaredNorm();
    if (!(n2 > 1e-24 * scale * scale)) return;  // degenerate axis (parallel edges, slivers)
    const double a0 = u.dot(p1), a1 = u.dot(q1), a2 = u.dot(r1);
    const double b0 = u.dot(p2), b1 = u.dot(q2), b2 = u.dot(r2);
    const double amin = std::min({a0, a1, a2}), amax = std::max({a0, a1, a2});
    const double bmin = std::min({b0, b1, b2}), bmax = std::max({b0, b1, b2});
    const double d = std::min(amax - bmin, bmax - amin) / std::sqrt(n2);
    best = std::min(best, d);
  };
  overlap(e1[0].cross(e1[1]), e1[0].norm() * e1[1].norm());
  overlap(e2[0].cross(e2[1]), e2[0].norm() * e2[1].norm());
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) overlap(e1[i].cross(e2[j]), e1[i].norm() * e2[j].norm());
  if (!std::isfinite(best)) return 0.0;  // every axis degenerate: no volume to penetrate
  return std::max(0.0, best);
}

}  // namespace lcol
