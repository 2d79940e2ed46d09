// Exact self-collision detection of a triangle mesh with fixed topology.
//
// A self-collision is a pair of closed triangles that share no vertex and intersect (see
// tri_tri.h for the exact semantics: touching counts). For each such pair the translational
// penetration depth PD (penetration.h, in the units of V) is computed, and the per-vertex
// energy of the LCollision paper's Algorithm 1: every pair adds PD^2 / 6 to each of its 6
// vertices, so sum(vertex_energy) == sum over pairs of PD^2 == energy.
//
// SelfCollisionDetector is built once per topology (F) and a reference pose; it builds a
// bounding-volume hierarchy over surface patches and, per pose, refits the boxes and
// recomputes the normal cones instead of rebuilding. detect() and collides() are const and
// thread-safe: many poses may be checked in parallel with one detector.
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

struct CollisionRequest {
  bool compute_depth = true;   // fill CollisionResult::depths (and the energies)
  bool compute_energy = true;  // fill vertex_energy and energy (needs compute_depth)
  // Also report pairs of triangles that share a vertex or an edge and still intersect
  // somewhere other than the shared part (fold-overs); they get no depth.
  bool adjacent = false;
};

struct CollisionResult {
  std::vector<std::array<int, 2>> pairs;           // (a, b), a < b, sorted ascending
  std::vector<double> depths;                      // PD per pair (same order), >= 0
  Eigen::VectorXd vertex_energy;                   // #V, PDe of Algorithm 1
  double energy = 0.0;                             // sum of vertex_energy = sum PD^2
  std::vector<std::array<int, 2>> adjacent_pairs;  // with request.adjacent, sorted, a < b
  bool colliding() const { return !pairs.empty(); }
};

struct DetectorOptions {
  // Skip the self-test of a surface patch whose triangle normals all lie strictly within a
  // half-space and whose boundary projects to a simple (star-shaped) polygon: such a patch
  // is an embedded height field and cannot intersect itself. Exact (conservative margins).
  bool normal_cone_culling = true;
};

// Work counters of one query (for benchmarks and diagnostics).
struct DetectorStats {
  std::int64_t node_pairs = 0;      // box-box tests
  std::int64_t triangle_tests = 0;  // exact triangle-triangle tests
  std::int64_t culled_patches = 0;  // patches skipped by the normal-cone test
};

class SelfCollisionDetector {
 public:
  // F: #F x 3 face list, reference: a pose (#V x 3) used to shape the hierarchy. Throws
  // InvalidArgument on out-of-range indices or non-finite coordinates.
  SelfCollisionDetector(const Faces& F, const Vertices& reference, DetectorOptions options = {});
  ~SelfCollisionDetector();
  SelfCollisionDetector(SelfCollisionDetector&&) noexcept;
  SelfCollisionDetector& operator=(SelfCollisionDetector&&) noexcept;

  // All self-collisions of pose V (#V x 3, same topology). Throws TopologyError if V has the
  // wrong number of rows, InvalidArgument if a coordinate is not finite.
  CollisionResult detect(const Vertices& V, const CollisionRequest& request = {},
                         DetectorStats* stats = nullptr) const;
  // Does V self-collide at all? Stops at the first colliding pair.
  bool collides(const Vertices& V) const;
  // detect() on many poses in parallel (TBB); result i belongs to poses[i].
  std::vector<CollisionResult> detect_many(const std::vector<Vertices>& poses,
                                           const CollisionRequest& request = {}) const;

  int num_vertices() const;
  int num_faces() const;
  const Faces& faces() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One-shot: builds a detector on V itself and runs it.
CollisionResult self_collisions(const Vertices& V, const Faces& F,
                                const CollisionRequest& request = {});

// Reference implementation: tests all #F*(#F-1)/2 pairs with the same exact triangle test.
// O(F^2); for tests on small meshes.
CollisionResult brute_force_self_collisions(const Vertices& V, const Faces& F,
                                            const CollisionRequest& request = {});

// Fills depths, vertex_energy and energy of `result` from its pairs (used by both paths).
void compute_depths_and_energy(const Vertices& V, const Faces& F, CollisionResult& result,
                               const CollisionRequest& request);

}  // namespace lcol
