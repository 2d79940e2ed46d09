// Translational penetration depth of two triangles.
//
// PD(t1, t2) = min ||d|| such that (t1 + d) and t2 have no common interior-crossing, i.e.
// the distance from the origin to the boundary of the Minkowski difference t1 - t2 when the
// origin lies in it, and 0 otherwise. For two triangles the facets of t1 - t2 have normals
// among n1, n2 and the 9 cross products e1_i x e2_j, so
//   PD = max(0, min over those unit axes u of min(max(t1.u) - min(t2.u), max(t2.u) - min(t1.u)))
// is exact (up to rounding). Units: those of the coordinates (metres for SCAPE). PD >= 0 and
// PD(t1, t2) == PD(t2, t1).
// Degenerate cases: axes shorter than 1e-12 of the product of the edge lengths (parallel
// edges, zero-area triangles) are skipped; coplanar triangles have PD 0 (a move off the
// plane of any length separates them); touching triangles have PD 0. Exactly 0 (decided by
// exact orientation signs) when one triangle lies in a closed half-space of the other's
// plane: coplanar pairs and a corner or an edge resting on the other triangle. A touch found
// only along an edge-edge axis (two edges meeting while each triangle straddles the other's
// plane) gets a depth at rounding level (~1e-16 of the coordinates). Face normals are taken
// from each triangle's two shortest edges (accurate for needles and mixed scales).
#pragma once
#include "mesh/mesh.h"

namespace lcol {

double triangle_penetration_depth(const Vec3& p1, const Vec3& q1, const Vec3& r1,
                                  const Vec3& p2, const Vec3& q2, const Vec3& r2);

// The same depth, and in `direction` the unit axis it is taken along, signed so that moving
// the first triangle (p1, q1, r1) by depth * direction (or the second by -depth * direction)
// brings the two to touching: the translational separation of least length. direction is
// zero when the depth is 0.
double triangle_penetration_depth(const Vec3& p1, const Vec3& q1, const Vec3& r1,
                                  const Vec3& p2, const Vec3& q2, const Vec3& r2, Vec3* direction);

}  // namespace lcol
