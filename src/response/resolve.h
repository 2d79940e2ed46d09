// Collision response (LCollision section 4.3): from a penetrating code Zall* find the nearest
// code the learned classifier calls collision-free, then certify it with the exact detector.
//
//   round r = 1..max_rounds, threshold t_1 = options.threshold,
//            t_{r+1} = min_threshold + (t_r - min_threshold) / 2:
//     Z_r = argmin ||Z - Z*||^2  subject to  classifier(Z) <= t_r,
//           solved by NLopt from Z_{r-1} (Z_0 = Z*); the constraint is taken in logit units,
//           logit(Z) - logit(t_r) + 1e-3 <= 0 (the same set, a hair inside), with value and
//           gradient from CollisionDetectorNet::logit_and_gradient: the float32 probability
//           rounds to 1 deep inside the colliding region and its gradient is then exactly 0,
//           which stalls any solver (probability_and_gradient is d sigmoid(logit) / d Z);
//     decode Z_r and run the exact SelfCollisionDetector; collision-free: certified, stop.
//   The result is certified (exact detector: no colliding pair) or certified == false: never
//   a silently wrong answer. Z is the last round's point either way.
//
// Shapes: z_star and Z are latent_dim() floats (Zall, nn/detector.h); meshes #V x 3 double
// (mesh units). Energies are the exact PDe-sums (sum of PD^2 over colliding pairs).
//
// This header uses forward declarations only (the networks and the exact detector live in
// nn/detector.h and collision/self_collision.h).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <string>

#include "mesh/mesh.h"

namespace lcol {

class PoseSpace;
class CollisionDetectorNet;
class SelfCollisionDetector;

enum class ResolveAlgorithm {
  Slsqp,        // NLopt LD_SLSQP (sequential quadratic programming; default)
  AuglagLbfgs,  // NLopt AUGLAG (augmented Lagrangian) with LD_LBFGS as the local optimiser
};
// "slsqp" | "auglag"; InvalidArgument otherwise.
ResolveAlgorithm parse_resolve_algorithm(const std::string& name);
std::string to_string(ResolveAlgorithm a);

struct ResolveOptions {
  double threshold = 0.5;       // classifier bound of the first round (the paper's)
  double min_threshold = 0.05;  // the bound the rounds tighten towards
  int max_rounds = 5;           // solves (each followed by one exact check)
  int max_iterations = 200;     // classifier evaluations per round (NLopt maxeval)
  double tolerance = 1e-6;      // relative tolerance on Z (xtol_rel) and on the objective
  double constraint_tolerance = 1e-6;  // NLopt's constraint tolerance (logit units)
  bool ftol = false;  // also stop on a relative objective change below `tolerance`
                      // (off: SLSQP then stops early at infeasible points of relu networks)
  ResolveAlgorithm algorithm = ResolveAlgorithm::Slsqp;
  // Bound Z to the pose space's latent box (where the detector was trained; widened per
  // coordinate to contain Z* when Z* lies outside it), so the answer never leaves the region
  // the classifier knows.
  bool keep_in_box = true;
};

struct ResolveResult {
  bool certified = false;       // decode(Z) has no self-collision (exact detector)
  bool solver_success = false;  // the last round's solve ended at classifier(Z) <= its bound
  // The paper's success: classifier(Z) <= options.threshold (0.5), whatever the rounds did.
  bool classifier_success = false;
  // NLopt's ending of the last round: success | ftol | xtol | maxeval (also our cap on
  // evaluations) | roundoff | failure.
  std::string solver_status;
  // Classifier evaluations (one forward + gradient pass each, logit_and_gradient) made by
  // the optimiser, summed over the rounds; the objective (closed form) is evaluated at the
  // same points. resolve's own check of each round's final point is not counted.
  int iterations = 0;
  double milliseconds = 0;      // wall time of resolve (solves, decodes, exact checks)
  double constraint = 0;        // classifier(Z), probability in [0, 1]
  double threshold = 0;         // the last round's bound
  double distance = 0;          // ||Z - Z*||
  int rounds = 0;               // solves run
  double energy_before = 0;     // exact PDe-sum of decode(Z*)
  double energy_after = 0;      // exact PDe-sum of decode(Z)
  int pairs_before = 0, pairs_after = 0;  // colliding triangle pairs (exact)
  Eigen::VectorXf Z;            // the final code
  Vertices mesh_before, mesh_after;  // decode(Z*), decode(Z)
};

// Throws InvalidArgument on bad options or a non-finite z_star, TopologyError when the
// detector, the pose space and the exact detector disagree (latent size, vertex count).
ResolveResult resolve(const PoseSpace& space, const CollisionDetectorNet& classifier,
                      const SelfCollisionDetector& exact, const float* z_star,
                      const ResolveOptions& options = {});

// The baseline the tests compare with: the first point along the steepest descent ray of the
// classifier from z_star, z_star - s g / ||g|| (g = d logit / d Z at z_star, the direction of d p / d Z), with p <= threshold,
// by bisection on s (stepping out until feasible, at most max_step). Returns the distance s
// (infinity when no feasible point was found), and the point in `z` when non-null.
double gradient_ray_distance(const CollisionDetectorNet& classifier, const float* z_star,
                             double threshold, double max_step, Eigen::VectorXf* z = nullptr);

// A second baseline: steepest descent on the logit with fixed steps of length `step` from
// z_star until p <= threshold (the last step bisected), at most max_steps steps. Returns the
// distance of the end point from z_star (infinity when it never got there).
double descent_path_distance(const CollisionDetectorNet& classifier, const float* z_star,
                             double threshold, double step, int max_steps,
                             Eigen::VectorXf* z = nullptr);

}  // namespace lcol
