// The exact self-collision check as the response stage uses it: a summary (colliding, pair
// count, energy) of SelfCollisionDetector::detect, behind a forward declaration so that the
// response headers stay small.
#pragma once
#include <memory>

#include "mesh/mesh.h"

namespace lcol {

class SelfCollisionDetector;

struct ExactCheck {
  bool colliding = false;
  int pairs = 0;        // colliding triangle pairs sharing no vertex
  double energy = 0;    // PDe-sum = sum of PD^2 over the pairs (mesh units^2)
};

// SelfCollisionDetector(F, reference) with the default options.
std::shared_ptr<const SelfCollisionDetector> make_exact_detector(const Faces& F,
                                                                 const Vertices& reference);
// detect(V) summarised (depths and energy included).
ExactCheck exact_check(const SelfCollisionDetector& det, const Vertices& V);
int exact_num_vertices(const SelfCollisionDetector& det);

}  // namespace lcol
