// Region distances: a coarse, cheap summary of how near the parts of a pose are to each other,
// per contact type, computed from the mesh alone (no collision test). They are the targets
// with which a learned detector's trunk is pretrained on unlabelled codes (nn/detector.h,
// DetectorNetOptions::pretrain_targets): every box code can be decoded for a fraction of an
// exact label's cost, and its region distances say where the body's parts are.
//
// Definition. K key vertices are chosen once by farthest-point sampling of the reference
// (clearance.h: from vertex 0, ties to the lower index; all #V when K >= #V) and each takes
// its region of the ContactRegions (contacts.h). For a contact type t = {a, b}:
//   a != b: the smallest distance |V_i - V_j| over key pairs with i in a, j in b (mesh units);
//   a == b: the smallest ratio |V_i - V_j| / |R_i - R_j| over key pairs inside a (R the
//           reference; pairs coincident in the reference are skipped): how far the region is
//           compressed, 1 at rest;
//   no such key pair (a region with fewer than 1 or 2 keys): +infinity.
// With K = 256 on SCAPE (32 regions) a region holds ~8 keys ~10 cm apart: far too coarse to
// decide a collision (contacts are millimetres deep), fine enough to say which parts are near.
//
// Targets (what the detector regresses, one per type): log(min(x, 1) + 0.01) with x the
// distance divided by `scale` (half the largest extent of the reference's bounding box: SCAPE
// ~0.9 m) for a != b, the ratio itself for a == b; infinity gives log(1.01).
#pragma once
#include <string>
#include <vector>

#include "collision/contacts.h"
#include "mesh/mesh.h"

namespace lcol {

struct RegionDistanceOptions {
  int keys = 256;  // K, farthest-point sample size (>= 2)
};

class RegionDistances {
 public:
  // reference: #V x 3 (finite), regions: built for the same reference (vertex_region() of
  // #V entries). InvalidArgument for keys < 2, a non-finite reference or a region map of
  // another vertex count.
  RegionDistances(const Vertices& reference, const ContactRegions& regions,
                  RegionDistanceOptions options = {});

  int types() const { return types_; }                        // T = R (R + 1) / 2
  int num_vertices() const { return nv_; }
  const std::vector<int>& keys() const { return keys_; }      // key vertex indices, FPS order
  double scale() const { return scale_; }                      // mesh units per unit of x
  const RegionDistanceOptions& options() const { return options_; }

  // The T raw values of pose V (#V x 3; TopologyError for another vertex count,
  // InvalidArgument for a non-finite key coordinate): distances (mesh units) for a != b,
  // ratios for a == b, +infinity for types without a key pair. out: T doubles. Thread-safe.
  void distances(const Vertices& V, double* out) const;
  // The T targets of pose V (see the header comment). out: T floats. Thread-safe.
  void targets(const Vertices& V, float* out) const;

 private:
  RegionDistanceOptions options_;
  int nv_ = 0, types_ = 0;
  double scale_ = 1;
  std::vector<int> keys_;
  // Key pairs grouped by type: pairs [start[t], start[t+1]) of pair_i/pair_j (indices into
  // keys_) belong to type t; inv_ref: 1 / reference distance for a == b, 1 otherwise.
  std::vector<int> start_, pair_i_, pair_j_;
  std::vector<double> inv_ref_;
  std::vector<char> same_;  // per type: a == b
};

}  // namespace lcol
