// Exact intersection tests between closed triangles and segments in 3D.
//
// Semantics: triangles and segments are closed point sets; two of them intersect when they
// have at least one point in common. Touching (a vertex on the other triangle, an edge
// crossing an edge, coplanar triangles sharing only a boundary point) counts as intersecting.
// All decisions are exact for the given double coordinates (only orient3d/orient2d signs
// from predicates.h are used), so a test is symmetric in its two arguments and in the order
// of the vertices, and coplanar configurations are decided by exact 2D tests.
// Degenerate triangles (collinear or repeated corners) are handled as the closed segment or
// point they are.
#pragma once
#include "mesh/mesh.h"

namespace lcol {

// Do closed triangles (p1,q1,r1) and (p2,q2,r2) intersect?
bool triangles_intersect(const Vec3& p1, const Vec3& q1, const Vec3& r1, const Vec3& p2,
                         const Vec3& q2, const Vec3& r2);

// Does the closed segment [a,b] intersect the closed triangle (p,q,r)?
bool segment_triangle_intersect(const Vec3& a, const Vec3& b, const Vec3& p, const Vec3& q,
                                const Vec3& r);

// Two triangles that share exactly the corner `v` (t1 = (v,a1,b1), t2 = (v,a2,b2)):
// do they intersect anywhere other than v? Exact also for degenerate (zero-area) triangles,
// taken as the segments [v, a] and [v, b]: a collinear t2 whose long edge passes through v
// meets t1 elsewhere only if one of those segments runs into t1's angle at v.
bool share_vertex_triangles_intersect_elsewhere(const Vec3& v, const Vec3& a1, const Vec3& b1,
                                                const Vec3& a2, const Vec3& b2);

// Two triangles that share the edge (u,w) (t1 = (u,w,c1), t2 = (u,w,c2)): do they intersect
// anywhere other than that edge? Only a coplanar fold-over can: c1 and c2 on the same side
// of the line uw within the common plane.
bool share_edge_triangles_intersect_elsewhere(const Vec3& u, const Vec3& w, const Vec3& c1,
                                              const Vec3& c2);

}  // namespace lcol
