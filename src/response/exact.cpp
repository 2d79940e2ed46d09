#include "response/exact.h"

#include "collision/self_collision.h"

namespace lcol {

std::shared_ptr<const SelfCollisionDetector> make_exact_detector(const Faces& F,
                                                                 const Vertices& reference) {
  return std::make_shared<const SelfCollisionDetector>(F, reference);
}

ExactCheck exact_check(const SelfCollisionDetector& det, const Vertices& V) {
  const CollisionResult r = det.detect(V);
  ExactCheck c;
  c.colliding = r.colliding();
  c.pairs = int(r.pairs.size());
  c.energy = r.energy;
  return c;
}

int exact_num_vertices(const SelfCollisionDetector& det) { return det.num_vertices(); }

}  // namespace lcol
