// The exact self-collision detector for translation units that also include nn/detector.h.
//
// nn/detector.h and collision/self_collision.h both declare a struct lcol::DetectorOptions
// (the learned detector's training options and the exact detector's culling switch), so no
// translation unit can include both headers. Code that holds a CollisionDetectorNet builds
// and queries the exact detector through these functions instead (defined in exact.cpp,
// which includes only collision/self_collision.h).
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
