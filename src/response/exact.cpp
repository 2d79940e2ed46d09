#include "response/exact.h"

#include <algorithm>

#include "collision/penetration.h"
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

PushField exact_push_field(const SelfCollisionDetector& det, const Vertices& V) {
  CollisionRequest q;
  q.compute_depth = false;  // the depths come with their axes below
  q.compute_energy = false;
  const CollisionResult r = det.detect(V, q);
  const Faces& F = det.faces();
  PushField p;
  p.colliding = r.colliding();
  p.D = Vertices::Zero(V.rows(), 3);
  Eigen::VectorXi count = Eigen::VectorXi::Zero(V.rows());
  for (const auto& pr : r.pairs) {
    const int a = pr[0], b = pr[1];
    Vec3 u;
    const double d = triangle_penetration_depth(V.row(F(a, 0)), V.row(F(a, 1)), V.row(F(a, 2)),
                                                V.row(F(b, 0)), V.row(F(b, 1)), V.row(F(b, 2)), &u);
    p.energy += d * d;
    const Vec3 s = 0.5 * d * u;
    for (int k = 0; k < 3; ++k) {
      p.D.row(F(a, k)) += s.transpose();
      p.D.row(F(b, k)) -= s.transpose();
      ++count[F(a, k)];
      ++count[F(b, k)];
    }
  }
  for (Eigen::Index i = 0; i < V.rows(); ++i)
    if (count[i] > 1) p.D.row(i) /= double(count[i]);
  return p;
}

}  // namespace lcol
