// Clearance of a pose: how far a mesh is from touching itself, as a smooth, cheap quantity
// that is informative on the collision-free side (where penetration depths are all zero).
//
// Definition. P vertices are chosen once by farthest-point sampling of the reference pose
// (deterministic: starting at vertex 0, ties to the lower index; all vertices when P >= #V).
// A pair (i, j) of chosen vertices is retained when their distance in the reference pose
// exceeds exclusion x h, h = the largest extent of the reference's bounding box: parts that
// are apart at rest (hand and hip, the two thighs) and can only meet by posing. The clearance
// of a pose V is the smallest distance |V_i - V_j| over the retained pairs, in the units of V,
// >= 0. It is an approximation (vertices, not triangles): it is small when the mesh is close
// to or in contact between such parts, it says nothing about pairs that are near at rest
// (armpit, crotch), and it is not a collision test (the exact one is self_collision.h).
// It is a Lipschitz function of V (constant 1 in the max norm over the chosen vertices), so a
// learned detector can regress it from the latent code as an auxiliary target.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "mesh/mesh.h"

namespace lcol {

struct ClearanceOptions {
  int points = 600;         // P, farthest-point sample size (>= 2)
  double exclusion = 0.12;  // pairs nearer than exclusion x h in the reference are ignored (>= 0)
};

// Farthest-point sampling of a reference pose (#V x 3, finite): n vertex indices, starting
// at vertex 0, each next the vertex farthest (Euclidean) from those chosen so far, ties to the
// lower index; fewer than n when the remaining vertices all coincide with chosen ones (all
// #V at most). Used by the clearance and by the region distances (region_distances.h).
std::vector<int> farthest_point_sample(const Vertices& reference, int n);

// The coordinates of vertices `points` of pose V, packed as 3 doubles each (x0 y0 z0 x1 ...),
// for the sampled-vertex quantities (clearance, region distances). TopologyError("<what>: ...")
// unless V has num_vertices rows; InvalidArgument for a non-finite coordinate of a chosen vertex.
std::vector<double> sampled_coordinates(const Vertices& V, const std::vector<int>& points, int num_vertices,
                                        const std::string& what);

// Throws InvalidArgument("<context>: ...", with the values) unless points >= 2 and the
// exclusion is finite and >= 0. Every entry point that takes clearance options calls it.
void check_clearance_options(const ClearanceOptions& options, const std::string& context);

class ClearanceEvaluator {
 public:
  // reference: #V x 3 (finite, #V >= 2). InvalidArgument for bad options or input, and when no
  // pair is retained (exclusion too large for the shape).
  explicit ClearanceEvaluator(const Vertices& reference, ClearanceOptions options = {});

  // The clearance of pose V (#V x 3, same vertex count: TopologyError otherwise;
  // InvalidArgument for a non-finite coordinate of a chosen vertex). Thread-safe.
  double clearance(const Vertices& V) const;

  const std::vector<int>& points() const { return points_; }  // chosen vertex indices, FPS order
  std::int64_t pairs() const { return std::int64_t(pair_i_.size()); }  // retained pairs
  int num_vertices() const { return nv_; }
  const ClearanceOptions& options() const { return options_; }

 private:
  ClearanceOptions options_;
  int nv_ = 0;
  std::vector<int> points_;
  std::vector<int> pair_i_, pair_j_;  // into points_, i < j
};

}  // namespace lcol
