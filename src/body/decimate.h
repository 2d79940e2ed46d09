// Deterministic decimation of the body and skin-weight transfer (CGAL, in decimate.cpp only).
#pragma once
#include <vector>

#include "body/skeleton.h"
#include "mesh/mesh.h"

namespace lcol {

struct DecimationOptions {
  int target_vertices = 2500;
  // Garland-Heckbert plane quadrics (true) or Lindstrom-Turk (false). Both with CGAL's
  // bounded-normal-change filter, which rejects collapses that flip a triangle.
  bool garland_heckbert = true;
};

struct DecimatedMesh {
  Vertices V;                       // #V x 3
  Faces F;                          // #F x 3, consistently oriented like the input
  std::vector<int> source_vertex;   // per vertex: the input vertex it survives from
  int boundary_edges = 0;           // edges with one incident triangle (0: closed)
  double min_triangle_area = 0;     // smallest triangle area (> 0: no degenerate faces)
  double seconds = 0;               // wall time of the simplification
  bool closed() const { return boundary_edges == 0; }
};

// Edge-collapse simplification of a triangle mesh (Surface_mesh_simplification) down to
// `target_vertices` vertices. Deterministic: the same input gives the same output (the
// algorithm is sequential and its priority queue breaks ties by edge index). Throws
// InvalidArgument when the input is not a valid manifold triangle mesh, when
// target_vertices < 4, or when the result has a degenerate (zero-area) triangle.
DecimatedMesh decimate_mesh(const Vertices& V, const Faces& F, const DecimationOptions& options = {});

// Skin weights for points near a triangle surface: each point takes the barycentric blend of
// the weights of the three corners of its closest point on (V, F), then keeps the
// `max_influences` largest and renormalises.
//
// Without `source_vertex` the closest point is searched on the whole surface (CGAL AABB
// tree). With it (one input vertex per point, e.g. DecimatedMesh::source_vertex) the search
// is restricted to the triangles within `rings` edge-rings of that vertex: a decimated
// vertex then cannot pick up the weights of a neighbouring finger or toe that happens to be
// closer in space than its own (coarse) surface patch.
SkinWeights transfer_weights(const Vertices& V, const Faces& F, const SkinWeights& weights,
                             const Vertices& points, const std::vector<int>& source_vertex = {},
                             int rings = 6, int max_influences = 8);

// Closest point of triangle (a, b, c) to p, as barycentric coordinates (l0, l1, l2) >= 0,
// sum 1 (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closest_point_barycentric(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

}  // namespace lcol
