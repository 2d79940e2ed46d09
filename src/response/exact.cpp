#include "response/exact.h"

#include <algorithm>

#include "collision/self_collision.h"

namespace lcol {

namespace {

std::vector<int> faces_of(const CollisionResult& r) {
  std::vector<int> f;
  f.reserve(2 * r.pairs.size());
  for (const auto& p : r.pairs) {
    f.push_back(p[0]);
    f.push_back(p[1]);
  }
  std::sort(f.begin(), f.end());
  f.erase(std::unique(f.begin(), f.end()), f.end());
  return f;
}

}  // namespace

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
  c.faces = faces_of(r);
  return c;
}

std::vector<int> exact_colliding_faces(const SelfCollisionDetector& det, const Vertices& V) {
  CollisionRequest q;
  q.compute_depth = false;
  q.compute_energy = false;
  return faces_of(det.detect(V, q));
}

bool exact_collides(const SelfCollisionDetector& det, const Vertices& V) { return det.collides(V); }

int exact_num_vertices(const SelfCollisionDetector& det) { return det.num_vertices(); }

}  // namespace lcol
