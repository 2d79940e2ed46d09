// Collision response (LCollision section 4.3): from a penetrating code Zall* find the nearest
// code the learned classifier calls collision-free, then certify it with the exact detector.
//
//   round r = 1..max_rounds, threshold t_1 = options.threshold,
//            t_{r+1} = min_threshold + (t_r - min_threshold) / 2:
//     Z_r = argmin ||Z - Z*||^2  subject to  classifier(Z) <= t_r   (options.metric: Latent;
//           Mesh minimises the decoded mesh's squared displacement to first order instead),
//           solved by NLopt from Z_{r-1} (Z_0 = Z*); the constraint is taken in logit units,
//           logit(Z) - logit(t_r) + 1e-3 <= 0 (the same set, a hair inside), with value and
//           gradient from CollisionDetectorNet::logit_and_gradient: the float32 probability
//           rounds to 1 deep inside the colliding region and its gradient is then exactly 0,
//           which stalls any solver (probability_and_gradient is d sigmoid(logit) / d Z);
//     decode Z_r and run the exact SelfCollisionDetector; collision-free: certified, stop.
//   Exact fallback (options.exact_fallback, default on): when no round certifies, the segment
//   from the last round's point Z_R towards an anchor code Z_a whose decoded mesh is exactly
//   collision-free (the reference pose's code, checked once by the Resolver) is bisected with
//   the exact detector (each check of a bisection is the yes / no query, which stops at the
//   first colliding pair), always keeping the free end: after fallback_steps checks Z is the free
//   end nearest Z_R found, Z = Z_R + t (Z_a - Z_R) with t in (0, 1] (fallback = true). The
//   classifier is not consulted there: the learned detector's false negatives (the codes it
//   calls free that collide) are what this repairs. Both ends lie in the box, so Z does too.
//   Local fallback (options.local_fallback, default on): before that whole segment, only the
//   latent blocks of the domains the remaining collisions involve move to the anchor's. A
//   domain k owns the coordinates Z0[k] and Zk (nn/embedding.h); the involvement of domain k
//   is sum over the colliding faces f of the mean attention M[k, i] of f's corners. One
//   domain at a time, the most involved one not yet moved (by the collisions of the latest
//   point checked), is set to the anchor's block and the point checked; the first free point
//   Z_S ends the search and [Z_R, Z_S] is bisected as above (fallback_domains = |S|). With
//   every domain moved Z_S is the anchor itself, so the local fallback always certifies, as
//   the whole-segment one does; it moves the body parts that collide and leaves the others.
//   Push fallback (options.push_fallback, default on): beside the anchor's, a fallback that
//   follows the exact collisions instead of the straight way to the reference pose. From Z_R,
//   with J the Jacobian of decode at Z_R (forward differences, one parallel batch of L
//   decodes) and D the separating displacement of the colliding pairs (exact_push_field:
//   each pair pushed apart along its penetration axis by its depth), the latent step dz =
//   argmin ||J dz - D||^2 (+ a 1e-6 ridge) is followed as far as needed: Z + s dz clamped to
//   the box for s = 1, 2, 4, ... (an exact check each) until a point is free, then [the last
//   colliding s, the free s] is bisected in push_bisect_steps yes / no checks; when the
//   energy stops falling first (twice in a row), the lowest-energy point of the ray becomes
//   the next iteration's start (at most push_iterations). Both fallbacks run (each followed
//   by the refinement below) and the answer whose decoded mesh moved less (mean vertex
//   displacement from decode(Z*)) is kept (pushed = true when it is the push's); when the
//   push finds no free point, the anchor's answer stands.
//   Exact refinement (options.exact_refine, default on): a certified Z is pulled back towards
//   Z* along the segment [Z*, Z] by the same bisection (Z* collides, Z is free): Z becomes
//   Z* + t (Z - Z*), the free end nearest Z* found in refine_steps checks (refine_t = t; the
//   learned constraint, tightened to be safe, stops short of or beyond the true boundary).
//   The result is certified (exact detector: no colliding pair) or certified == false (no
//   anchor, or fallback off): never a silently wrong answer.
//
// Shapes: z_star and Z are latent_dim() floats (Zall, nn/detector.h); meshes #V x 3 double
// (mesh units). Energies are the exact PDe-sums (sum of PD^2 over colliding pairs).
//
// This header uses forward declarations only (the networks and the exact detector live in
// nn/detector.h and collision/self_collision.h).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "mesh/mesh.h"
#include "nn/embedding.h"  // MatrixXfR (no libtorch)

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

// The distance the rounds minimise.
enum class ResolveMetric {
  Latent,  // ||Z - Z*||^2 (the paper's)
  // (Z - Z*)^T G (Z - Z*), G = L J^T J / trace(J^T J) + I with J (3#V x L) the Jacobian of
  // decode at Z* (forward differences, L extra decodes per pose): the decoded mesh's squared
  // vertex displacement to first order plus the latent distance, each scaled to a mean
  // eigenvalue of 1 (the latent term keeps the solve where the linearisation holds). Prefers
  // the directions that move the mesh least. (Should J not be finite, which a finite code's
  // decode never gives, the rounds fall back to the latent metric.)
  Mesh,
};
// "latent" | "mesh"; InvalidArgument otherwise.
ResolveMetric parse_resolve_metric(const std::string& name);
std::string to_string(ResolveMetric m);

struct ResolveOptions {
  double threshold = 0.5;       // classifier bound of the first round (the paper's)
  double min_threshold = 0.05;  // the bound the rounds tighten towards
  // Solves (each followed by one exact check). 2: with the exact fallback behind them, more
  // rounds cost time and barely move the result (SCAPE, 200 poses: median 124 / 202 / 256 /
  // 335 ms for 1 / 2 / 3 / 5 rounds, mean drift 65.7 / 64.3 / 63.9 / 62.4 mm).
  int max_rounds = 2;
  int max_iterations = 200;     // classifier evaluations per round (NLopt maxeval)
  double tolerance = 1e-6;      // relative tolerance on Z (xtol_rel) and on the objective
  double constraint_tolerance = 1e-6;  // NLopt's constraint tolerance (logit units)
  bool ftol = false;  // also stop on a relative objective change below `tolerance`
                      // (off: SLSQP then stops early at infeasible points of relu networks)
  ResolveAlgorithm algorithm = ResolveAlgorithm::Slsqp;
  ResolveMetric metric = ResolveMetric::Latent;
  // Bound Z to the pose space's latent box (where the detector was trained; widened per
  // coordinate to contain Z* when Z* lies outside it), so the answer never leaves the region
  // the classifier knows.
  bool keep_in_box = true;
  // Exact fallback (see above): bisection towards the anchor when the rounds do not certify.
  bool exact_fallback = true;
  int fallback_steps = 12;  // exact checks of the bisection (the segment to 2^-12 of its length)
  // Exact refinement of a certified result towards Z* (see above).
  bool exact_refine = true;
  int refine_steps = 10;
  // Local fallback (see above): move the colliding domains' blocks first.
  bool local_fallback = true;
  // Push fallback (see above), tried beside the anchor's; kept when its mesh moved less.
  bool push_fallback = true;
  int push_iterations = 6;     // rays followed from Z_R (each from the last one's best point)
  int push_bisect_steps = 6;   // yes / no checks of the bisection on the free ray's last step
};

struct ResolveResult {
  bool certified = false;       // decode(Z) has no self-collision (exact detector)
  bool solver_success = false;  // the last round's solve ended at classifier(Z) <= its bound
  // The paper's success: classifier(Z_R) <= options.threshold (0.5) at the last round's
  // point Z_R, whatever the rounds did (before any fallback).
  bool classifier_success = false;
  // NLopt's ending of the last round: success | ftol | xtol | maxeval (also our cap on
  // evaluations) | roundoff | failure; or free_start: decode(Z*) is exactly collision-free,
  // so Z = Z* is returned as it is (certified, no round run; solver_success and
  // classifier_success then judge the classifier at Z*).
  std::string solver_status;
  // Classifier evaluations (one forward + gradient pass each, logit_and_gradient) made by
  // the optimiser, summed over the rounds; the objective (closed form) is evaluated at the
  // same points. resolve's own check of each round's final point is not counted.
  int iterations = 0;
  double milliseconds = 0;      // wall time of resolve (solves, decodes, exact checks)
  double constraint = 0;        // classifier(Z) of the final Z, probability in [0, 1]
  double round_constraint = 0;  // classifier(Z_R) at the last round's point (before fallback
                                // and refinement): solver_success = round_constraint <= threshold
  double threshold = 0;         // the last round's bound
  double distance = 0;          // ||Z - Z*||
  int rounds = 0;               // solves run
  double energy_before = 0;     // exact PDe-sum of decode(Z*)
  double energy_after = 0;      // exact PDe-sum of decode(Z)
  int pairs_before = 0, pairs_after = 0;  // colliding triangle pairs (exact)
  bool fallback = false;        // certified by the exact fallback, not by a round
  double refine_t = 1;          // the refinement's t (1: not refined, or nothing nearer found)
  int fallback_domains = 0;     // domains whose blocks the fallback moved (z0: all; 0: none;
                                // a pushed answer keeps the anchor fallback's count)
  bool pushed = false;          // the fallback's answer is the push fallback's
  bool given_anchor = false;    // the fallback headed for solve()'s anchor argument (free there)
  int exact_checks = 0;         // exact checks of candidate points (rounds, fallback, refinement)
  Eigen::VectorXf Z;            // the final code
  Vertices mesh_before, mesh_after;  // decode(Z*), decode(Z)
};

// Stateful solver for many poses of one pose space and detector: checks the parts agree and
// finds the fallback anchor once (encode(reference) when its decoded mesh is exactly free,
// else the centre of the latent box when that is; none otherwise). Keeps references to its
// arguments. solve() is const and may run concurrently from several threads.
class Resolver {
 public:
  // Throws InvalidArgument on bad options, TopologyError when the detector, the pose space
  // and the exact detector disagree (latent size, vertex count).
  Resolver(const PoseSpace& space, const CollisionDetectorNet& classifier,
           const SelfCollisionDetector& exact, const ResolveOptions& options = {});
  // z_star: latent_dim() floats. Throws InvalidArgument for a null or non-finite code.
  // residual (#V x 3, optional): added to every decoded mesh before its exact check, so that
  // what is certified is decode(Z) + residual (mesh_before / mesh_after include it; the
  // classifier still judges Z alone). With residual = input - decode(Z*) the answer is the
  // input moved by the response's displacement (`resolve --input --keep-detail`). The anchor
  // fallback runs only when decode(anchor) + residual is free; the push fallback always.
  // anchor (latent_dim() floats, optional): takes the Resolver's anchor's place in this
  // solve's fallback when its mesh decode(anchor) (+ residual) is exactly free (one exact
  // check, counted, made only when a fallback runs; given_anchor = true); otherwise the
  // Resolver's own anchor serves. `resolve --sequence` passes the previous frame's answer,
  // so a frame's fallback heads for where the body was one frame before. InvalidArgument
  // when it is not finite.
  ResolveResult solve(const float* z_star, const Vertices* residual = nullptr,
                      const float* anchor = nullptr) const;
  // The answer for a start already known to be exactly collision-free: `mesh` itself (#V x 3,
  // the start's mesh: decode(z_star), or the input mesh z_star encodes), certified, Z = z_star,
  // solver_status free_start, no round run (solve() returns this for a free decode(z_star)).
  ResolveResult as_is(const float* z_star, Vertices mesh) const;
  // Replaces the anchor (latent_dim() floats); throws InvalidArgument unless it is finite and
  // its decoded mesh is exactly collision-free.
  void set_anchor(const float* z);
  bool has_anchor() const { return anchor_.size() > 0; }
  const Eigen::VectorXf& anchor() const { return anchor_; }  // empty when none
  const ResolveOptions& options() const { return options_; }

 private:
  // Bisection on t in [a, b] along path(t), path(a) colliding and path(b) = zb free (mb its
  // mesh): steps yes / no checks, always keeping the free end; zb / mb become the free end
  // found, whose t is returned.
  double bisect_path(const std::function<Eigen::VectorXf(double)>& path, double a, double b,
                     int steps, Eigen::VectorXf& zb, Vertices& mb, ResolveResult& r,
                     const Vertices* R) const;
  // Bisection with the exact detector on [colliding, free] (free_mesh: decode(free)); sets
  // r.Z / mesh_after / certified to the free end found and returns its parameter in (0, 1].
  double exact_bisect(const Eigen::VectorXf& colliding, const Eigen::VectorXf& free,
                      Vertices free_mesh, int steps, ResolveResult& r, const Vertices* R) const;
  // The fallback from the last round's point zr (colliding; faces: its colliding faces)
  // towards `anchor`, whose mesh anchor_mesh = decode(anchor) (+ R) is free.
  void fallback(const Eigen::VectorXf& zr, std::vector<int> faces, const Eigen::VectorXf& anchor,
                const Vertices& anchor_mesh, ResolveResult& r, const Vertices* R) const;
  // The push fallback from zr (colliding, V = decode(zr)) within [lo, hi] (empty: no box):
  // true and z / mesh set to an exactly free point, or false; counts its checks in r.
  bool push(const Eigen::VectorXf& zr, Vertices V, const std::vector<double>& lo,
            const std::vector<double>& hi, Eigen::VectorXf& z, Vertices& mesh,
            ResolveResult& r, const Vertices* R) const;
  // J (3#V x L, row-major vertex order) of decode at z (V = decode(z) (+ R)), forward
  // differences.
  Eigen::MatrixXd decode_jacobian(const Eigen::VectorXf& z, const Vertices& V, const Vertices* R) const;
  // decode(z) (+ R when R is non-null): the mesh every exact check of a solve sees.
  Vertices decoded(const float* z, const Vertices* R) const;
  // G of ResolveMetric::Mesh at z (V = decode(z) (+ R)).
  Eigen::MatrixXd mesh_metric(const Eigen::VectorXf& z, const Vertices& V, const Vertices* R) const;
  // Involvement of each domain in a set of faces (z0 numbers, see above).
  Eigen::VectorXd involvement(const std::vector<int>& faces) const;
  // The coordinates of domain k: Z0[k] and the k-th level-2 block.
  void copy_block(int k, const Eigen::VectorXf& from, Eigen::VectorXf& to) const;

  const PoseSpace& space_;
  const CollisionDetectorNet& net_;
  const SelfCollisionDetector& exact_;
  ResolveOptions options_;
  Eigen::VectorXf anchor_;
  Vertices anchor_mesh_;  // decode(anchor_), decoded once
  int z0_ = 0, z2_ = 0;    // domains and the size of each level-2 block
  Eigen::MatrixXd face_attention_;  // z0 x #F: mean attention of each face's corners
};

// Mean vertex displacement between two meshes of one topology (mesh units): the drift of a
// response, mean over i of ||a_i - b_i|| (0 for empty meshes). The push fallback keeps the
// answer with the smaller one; `resolve` reports it as drift_mm.
double mean_displacement(const Vertices& a, const Vertices& b);

// One-shot: Resolver(space, classifier, exact, options).solve(z_star) (finds the anchor each
// call; use a Resolver for many poses).
ResolveResult resolve(const PoseSpace& space, const CollisionDetectorNet& classifier,
                      const SelfCollisionDetector& exact, const float* z_star,
                      const ResolveOptions& options = {});

// The baseline the tests compare with: the first point along the steepest descent ray of the
// classifier from z_star, z_star - s g / ||g|| (g = d logit / d Z at z_star, the direction of d p / d Z), with p <= threshold,
// by bisection on s (stepping out until feasible, at most max_step). Returns the distance s
// (infinity when no feasible point was found), and the point in `z` when non-null.
double gradient_ray_distance(const CollisionDetectorNet& classifier, const float* z_star,
                             double threshold, double max_step, Eigen::VectorXf* z = nullptr);
// The same for every row of Z_star (M x L) at once, in lockstep: one batched gradient, then
// one batched probability pass per bracketing or bisection step over the rows still open
// (what active learning's boundary strategy needs for thousands of candidates). Returns the M
// distances (infinity where none was found) and, when Z is non-null, the M x L end points
// (rows without one: their start). Each row equals gradient_ray_distance of that row up to
// the float rounding of batched products.
Eigen::VectorXd gradient_ray_distances(const CollisionDetectorNet& classifier,
                                       const MatrixXfR& Z_star, double threshold, double max_step,
                                       MatrixXfR* Z = nullptr);

// A second baseline: steepest descent on the logit with fixed steps of length `step` from
// z_star until p <= threshold (the last step bisected), at most max_steps steps. Returns the
// distance of the end point from z_star (infinity when it never got there).
double descent_path_distance(const CollisionDetectorNet& classifier, const float* z_star,
                             double threshold, double step, int max_steps,
                             Eigen::VectorXf* z = nullptr);

}  // namespace lcol
