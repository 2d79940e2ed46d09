#include "exact_reference.h"

#include <algorithm>

#include "collision/self_collision.h"

namespace lcol::test {

int brute_force_pairs(const Vertices& V, const Faces& F) {
  return int(brute_force_self_collisions(V, F).pairs.size());
}

std::vector<int> brute_force_faces(const Vertices& V, const Faces& F) {
  std::vector<int> faces;
  for (const auto& p : brute_force_self_collisions(V, F).pairs) faces.insert(faces.end(), {p[0], p[1]});
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  return faces;
}

Eigen::VectorXd brute_force_vertex_energy(const Vertices& V, const Faces& F) {
  return brute_force_self_collisions(V, F).vertex_energy;
}

}  // namespace lcol::test
