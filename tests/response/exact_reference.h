// Independent exact checks for the response tests (brute force), in their own translation
// unit.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "mesh/mesh.h"

namespace lcol::test {

// Colliding pairs of V by the O(F^2) brute-force reference.
int brute_force_pairs(const Vertices& V, const Faces& F);
// The faces of those pairs, distinct and ascending (empty: V is free).
std::vector<int> brute_force_faces(const Vertices& V, const Faces& F);
// Per-vertex PDe (Algorithm 1) of V, from the brute-force reference.
Eigen::VectorXd brute_force_vertex_energy(const Vertices& V, const Faces& F);

}  // namespace lcol::test
