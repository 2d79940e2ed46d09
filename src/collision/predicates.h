// Exact geometric predicates on double coordinates.
//
// Each predicate first evaluates a floating-point determinant with a static error bound
// (Shewchuk's style); when the sign is not certain it recomputes the determinant exactly in
// rational arithmetic (GMP). The returned sign is therefore always the sign of the exact
// determinant of the given doubles.
#pragma once
#include "mesh/mesh.h"

namespace lcol {

// Sign of det[b-a; c-a; d-a] (rows): +1 if d lies on the side of plane (a,b,c) that the
// normal (b-a)x(c-a) points away from... precisely: +1 when (b-a)x(c-a) . (d-a) > 0,
// -1 when < 0, 0 when the four points are coplanar.
int orient3d(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Sign of (b-a) x (c-a) in 2D: +1 counter-clockwise, -1 clockwise, 0 collinear.
int orient2d(double ax, double ay, double bx, double by, double cx, double cy);

// Number of calls that needed the exact fallback since program start (diagnostics).
long long exact_fallback_count();

}  // namespace lcol
