#include "exact_reference.h"

#include "collision/self_collision.h"

namespace lcol::test {

int brute_force_pairs(const Vertices& V, const Faces& F) {
  return int(brute_force_self_collisions(V, F).pairs.size());
}

Eigen::VectorXd brute_force_vertex_energy(const Vertices& V, const Faces& F) {
  return brute_force_self_collisions(V, F).vertex_energy;
}

}  // namespace lcol::test
