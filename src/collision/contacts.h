// Contact types: which parts of a mesh touch, read off the exact detector's triangle pairs.
//
// One exact query already finds every intersecting pair of triangles; its yes/no answer is
// one bit of it. Contact types keep a coarse map of where: the reference mesh is split into
// R regions, and a pose's contact types are the unordered region pairs {a, b} (a == b
// allowed: a fold inside one region) of its intersecting triangle pairs. They are labels of
// the same query (no extra exact test), and a detector can be taught each type as its own
// simpler boundary (nn/detector.h, the contact head).
//
// Regions (deterministic; a function of the reference and R only): R seeds chosen by
// farthest-point sampling in the geodesic distance along the reference's edges (Dijkstra,
// edge length = Euclidean length in the reference), starting at vertex 0, ties to the lower
// index; every vertex then belongs to its geodesically nearest seed (ties: the earlier seed).
// A vertex unreachable from every seed so far is at infinite distance, so the next seed is
// taken from an unreached component first; a vertex reached by no seed (R smaller than the
// number of components) is in region 0. A face's region is its first vertex's (F(f, 0)).
//
// Types: T = R (R + 1) / 2, type_index(a, b) for a <= b = a R - a (a - 1) / 2 + (b - a),
// i.e. row-major over the upper triangle: (0,0), (0,1), ..., (0,R-1), (1,1), ...
// A pose's types are stored as a bit row of ceil(T / 8) bytes: type t is bit t % 8 of
// byte t / 8 (the /contacts layout of data/samples.h).
#pragma once
#include <cstdint>
#include <vector>

#include "collision/self_collision.h"
#include "mesh/mesh.h"

namespace lcol {

class ContactRegions {
 public:
  // reference: #V x 3 (finite), F: #F x 3 (indices in [0, #V)); regions: R in [1, #V].
  // InvalidArgument for bad input.
  ContactRegions(const Vertices& reference, const Faces& F, int regions);

  int regions() const { return regions_; }
  int types() const { return regions_ * (regions_ + 1) / 2; }  // T
  int row_bytes() const { return (types() + 7) / 8; }
  const std::vector<int>& seeds() const { return seeds_; }                // R vertex indices
  const std::vector<int>& vertex_region() const { return vertex_region_; }  // #V, in [0, R)
  const std::vector<int>& face_region() const { return face_region_; }      // #F, in [0, R)

  // The type of regions a and b (either order; InvalidArgument outside [0, R)).
  int type_index(int a, int b) const;

  // Clears row (row_bytes() bytes) and sets the bits of the types of result.pairs (face
  // indices into F; InvalidArgument for an index outside [0, #F)).
  void mark(const CollisionResult& result, std::uint8_t* row) const;

 private:
  int regions_ = 0;
  std::vector<int> seeds_, vertex_region_, face_region_;
};

// Bit t of a contact row (row_bytes() bytes).
inline bool contact_bit(const std::uint8_t* row, int t) { return (row[t >> 3] >> (t & 7)) & 1; }
inline int contact_types(int regions) { return regions * (regions + 1) / 2; }
inline int contact_row_bytes(int regions) { return (contact_types(regions) + 7) / 8; }

// The regions {a, b}, a <= b, of type t of R regions (the inverse of type_index).
// InvalidArgument unless R >= 1 and 0 <= t < T.
struct ContactTypePair {
  int a = 0, b = 0;
};
ContactTypePair contact_type_pair(int regions, int t);

// The types missed most often: those with positives[t] - hits[t] > 0, most missed first (ties:
// the lower type), at most n of them. positives, hits: T counts each (InvalidArgument when
// their sizes differ or n < 0).
std::vector<int> most_missed_types(const std::vector<std::int64_t>& positives,
                                   const std::vector<std::int64_t>& hits, int n);

}  // namespace lcol
