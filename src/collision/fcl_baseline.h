// FCL 0.7 baselines for exact self-collision (the paper's Table 3 and our benchmarks).
// Both return the pairs (a, b), a < b, sorted ascending, of triangles that share no vertex
// and that FCL's triangle test reports as intersecting. Each call builds FCL's hierarchy
// from scratch, as a user of FCL would per new pose.
#pragma once
#include <array>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

// As the paper used FCL: BVHModel<OBBRSS> of the mesh collided with itself through the public
// fcl::collide API (all contacts requested), then pairs sharing a vertex filtered out.
std::vector<std::array<int, 2>> fcl_paper_self_collisions(const Vertices& V, const Faces& F);

// FCL with a proper self-traversal: BVHModel<AABB>, a MeshCollisionTraversalNode subclass
// that skips triangle pairs sharing a vertex, run with fcl::detail::selfCollide.
std::vector<std::array<int, 2>> fcl_self_traversal_collisions(const Vertices& V,
                                                              const Faces& F);

}  // namespace lcol
