// A learned detector with an exact fallback: the cascade whose band evaluate chooses
// (DetectorEvaluation::defer_lo / defer_hi) and apply_deferral_band scores, as a detector
// to query. Every code goes through the network; codes with probability lo <= p < hi are
// decoded (PoseSpace::decode_one) and checked by the exact detector
// (SelfCollisionDetector::collides: right by construction); p < lo is answered free and
// p >= hi colliding, as the network says. [0, +inf) defers everything (exact detection from
// codes), lo == hi defers nothing (the network at threshold lo).
//
// Shapes: Z is float M x latent_dim (rows are Zall codes of the pose space); answers are
// per row. The detector and the pose space are held by reference and must outlive the
// cascade; detect() is const and thread-safe.
#pragma once
#include <cstdint>

#include "collision/self_collision.h"
#include "nn/detector.h"
#include "nn/pose_space.h"

namespace lcol {

struct CascadeResult {
  Eigen::VectorXf probability;                               // M, the network's P(colliding)
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> colliding;  // M, the cascade's answer (1: colliding)
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> deferred;   // M, 1: answered by the exact detector
  std::int64_t deferred_count = 0;                           // sum of deferred
  double network_seconds = 0;  // wall time of the network pass (all rows)
  double exact_seconds = 0;    // wall time of decoding and checking the deferred rows
};

struct CascadeOptions {
  double lo = 0, hi = 0;  // the band [lo, hi): 0 <= lo <= hi (hi may be +infinity)
  int threads = 1;        // exact checks in parallel (TBB) when > 1; the network's threads
                          // are set_detector_threads'
};

class CascadeDetector {
 public:
  // Throws InvalidArgument unless 0 <= lo <= hi and threads >= 1, TopologyError when the
  // detector was trained for other codes than the pose space's (latent_dim, z0).
  CascadeDetector(const CollisionDetectorNet& net, const PoseSpace& space, const CascadeOptions& options);

  // Answers for every row of Z (M x latent_dim; InvalidArgument for other column counts).
  CascadeResult detect(const MatrixXfR& Z) const;

  const CascadeOptions& options() const { return options_; }

 private:
  const CollisionDetectorNet* net_;
  const PoseSpace* space_;
  CascadeOptions options_;
  SelfCollisionDetector exact_;
};

}  // namespace lcol
