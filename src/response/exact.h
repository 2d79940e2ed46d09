// The exact self-collision check as the response stage uses it: a summary (colliding, pair
// count, energy, the faces involved) of SelfCollisionDetector::detect, and the cheaper yes/no
// and faces-only queries, behind a forward declaration so that the response headers stay small.
#pragma once
#include <memory>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

class SelfCollisionDetector;

struct ExactCheck {
  bool colliding = false;
  int pairs = 0;        // colliding triangle pairs sharing no vertex
  double energy = 0;    // PDe-sum = sum of PD^2 over the pairs (mesh units^2)
  std::vector<int> faces;  // the faces of those pairs, distinct, ascending (0-based rows of F)
};

// SelfCollisionDetector(F, reference) with the default options.
std::shared_ptr<const SelfCollisionDetector> make_exact_detector(const Faces& F,
                                                                 const Vertices& reference);
// detect(V) summarised (depths and energy included).
ExactCheck exact_check(const SelfCollisionDetector& det, const Vertices& V);
// The faces of the colliding pairs (distinct, ascending; empty: V is free), without depths.
std::vector<int> exact_colliding_faces(const SelfCollisionDetector& det, const Vertices& V);
// det.collides(V): yes / no, stopping at the first colliding pair.
bool exact_collides(const SelfCollisionDetector& det, const Vertices& V);
int exact_num_vertices(const SelfCollisionDetector& det);

// The separating displacement of V's self-collisions (what the response's push fallback
// follows): for each colliding pair (a, b), with penetration depth d along its unit axis u
// (triangle_penetration_depth with a direction: moving a by d u, or b by -d u, separates
// them), a's corners get +d u / 2 and b's -d u / 2; D holds, per vertex, the mean of these
// over the pairs it is a corner of (zero at every other vertex). Units: those of V.
struct PushField {
  bool colliding = false;
  double energy = 0;  // sum of d^2 over the pairs (the PDe-sum of exact_check)
  Vertices D;         // #V x 3
};
PushField exact_push_field(const SelfCollisionDetector& det, const Vertices& V);

}  // namespace lcol
