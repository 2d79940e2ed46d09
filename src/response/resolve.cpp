#include "response/resolve.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <nlopt.hpp>
#include <vector>

#include "mesh/errors.h"
#include "nn/detector.h"
#include "nn/pose_space.h"
#include "response/exact.h"

namespace lcol {

ResolveAlgorithm parse_resolve_algorithm(const std::string& name) {
  if (name == "slsqp") return ResolveAlgorithm::Slsqp;
  if (name == "auglag") return ResolveAlgorithm::AuglagLbfgs;
  throw InvalidArgument("unknown response algorithm '" + name + "' (expected slsqp or auglag)");
}

std::string to_string(ResolveAlgorithm a) {
  return a == ResolveAlgorithm::Slsqp ? "slsqp" : "auglag";
}

namespace {

constexpr double kPClamp = 1e-12;  // thresholds are in (0, 1) already
// The solver's bound sits this far (logit units) inside the round's bound, so that a point
// NLopt accepts within its constraint tolerance still has p <= threshold.
constexpr double kLogitMargin = 1e-3;

double logit(double p) {
  p = std::clamp(p, kPClamp, 1 - kPClamp);
  return std::log(p / (1 - p));
}

struct RoundState {
  const CollisionDetectorNet* net = nullptr;
  const float* z_star = nullptr;
  int L = 0;
  double bound = 0;      // logit bound used by the solver (limit - margin)
  double limit = 0;      // logit of the round's probability bound
  int evals = 0, max_evals = 0;
  nlopt::opt* opt = nullptr;
  std::vector<float> zf, gf;
  // Best point seen with p <= threshold (by distance to z*).
  bool have_feasible = false;
  double best_f = std::numeric_limits<double>::infinity();
  std::vector<double> best_x;
};

double objective(unsigned n, const double* x, double* grad, void* data) {
  const auto* s = static_cast<const RoundState*>(data);
  double f = 0;
  for (unsigned i = 0; i < n; ++i) {
    const double d = x[i] - double(s->z_star[i]);
    f += d * d;
    if (grad) grad[i] = 2 * d;
  }
  return f;
}

double constraint(unsigned n, const double* x, double* grad, void* data) {
  auto* s = static_cast<RoundState*>(data);
  for (unsigned i = 0; i < n; ++i) s->zf[i] = float(x[i]);
  const double l = s->net->logit_and_gradient(s->zf.data(), s->gf.data());
  ++s->evals;
  if (grad)
    for (unsigned i = 0; i < n; ++i) grad[i] = double(s->gf[i]);
  if (l <= s->limit) {
    double f = 0;
    for (unsigned i = 0; i < n; ++i) f += (x[i] - s->z_star[i]) * (x[i] - s->z_star[i]);
    if (f < s->best_f) {
      s->have_feasible = true;
      s->best_f = f;
      s->best_x.assign(x, x + n);
    }
  }
  if (s->evals >= s->max_evals && s->opt) s->opt->force_stop();
  return l - s->bound;
}

// AUGLAG wants the objective and the constraint through the same interface; same functions.
void check_options(const ResolveOptions& o) {
  auto bad = [](const std::string& what) { throw InvalidArgument("resolve: " + what); };
  if (!(o.threshold > 0 && o.threshold < 1)) bad("threshold must be in (0, 1)");
  if (!(o.min_threshold > 0 && o.min_threshold <= o.threshold))
    bad("min_threshold must be in (0, threshold]");
  if (o.max_rounds < 1) bad("max_rounds must be >= 1");
  if (o.max_iterations < 1) bad("max_iterations must be >= 1");
  if (!(o.tolerance > 0) || !(o.constraint_tolerance > 0)) bad("tolerances must be > 0");
  if (o.fallback_steps < 1 || o.fallback_steps > 60) bad("fallback_steps must be in 1..60");
  if (o.refine_steps < 1 || o.refine_steps > 60) bad("refine_steps must be in 1..60");
}

const char* result_name(nlopt::result r) {
  switch (r) {
    case nlopt::SUCCESS: return "success";
    case nlopt::STOPVAL_REACHED: return "stopval";
    case nlopt::FTOL_REACHED: return "ftol";
    case nlopt::XTOL_REACHED: return "xtol";
    case nlopt::MAXEVAL_REACHED: return "maxeval";
    case nlopt::MAXTIME_REACHED: return "maxtime";
    default: return "failure";
  }
}

// One constrained solve from x (in place); returns the evaluations used.
int solve_round(std::string& status, const CollisionDetectorNet& net, const float* z_star, std::vector<double>& x,
                double threshold, const ResolveOptions& o, const std::vector<double>& lo,
                const std::vector<double>& hi) {
  const unsigned n = unsigned(x.size());
  RoundState s;
  s.net = &net;
  s.z_star = z_star;
  s.L = int(n);
  s.limit = logit(threshold);
  s.bound = s.limit - kLogitMargin;
  s.max_evals = o.max_iterations;
  s.zf.resize(n);
  s.gf.resize(n);
  nlopt::opt opt;
  nlopt::opt local;
  if (o.algorithm == ResolveAlgorithm::Slsqp) {
    opt = nlopt::opt(nlopt::LD_SLSQP, n);
  } else {
    opt = nlopt::opt(nlopt::AUGLAG, n);
    local = nlopt::opt(nlopt::LD_LBFGS, n);
    local.set_xtol_rel(o.tolerance);
    local.set_ftol_rel(o.tolerance);
    local.set_maxeval(o.max_iterations);
    opt.set_local_optimizer(local);
  }
  s.opt = &opt;
  opt.set_min_objective(objective, &s);
  opt.add_inequality_constraint(constraint, &s, o.constraint_tolerance);
  opt.set_xtol_rel(o.tolerance);
  opt.set_ftol_rel(o.ftol ? o.tolerance : 0);
  opt.set_maxeval(o.max_iterations);
  if (!lo.empty()) {
    opt.set_lower_bounds(lo);
    opt.set_upper_bounds(hi);
  }
  double f = 0;
  try {
    status = result_name(opt.optimize(x, f));
  } catch (const nlopt::forced_stop&) {
    status = "maxeval";
  } catch (const nlopt::roundoff_limited&) {
    status = "roundoff";
  } catch (const std::runtime_error&) {  // generic NLopt failure: keep the best point seen
    status = "failure";
  }
  // Prefer the returned point when it is feasible, else the nearest feasible point seen.
  std::vector<float> zf(n);
  for (unsigned i = 0; i < n; ++i) zf[i] = float(x[i]);
  const double p = net.probability(zf.data());
  if (!(p <= threshold) && s.have_feasible) x = s.best_x;
  return s.evals;
}

}  // namespace

Resolver::Resolver(const PoseSpace& space, const CollisionDetectorNet& classifier,
                   const SelfCollisionDetector& exact, const ResolveOptions& options)
    : space_(space), net_(classifier), exact_(exact), options_(options) {
  check_options(options_);
  const int L = space_.latent_dim();
  if (net_.latent_dim() != L)
    throw TopologyError("resolve: the detector takes codes of " +
                        std::to_string(net_.latent_dim()) + " numbers, the pose space has " +
                        std::to_string(L));
  if (exact_num_vertices(exact_) != int(space_.reference().rows()))
    throw TopologyError("resolve: the exact detector is for " +
                        std::to_string(exact_num_vertices(exact_)) + " vertices, the pose space has " +
                        std::to_string(space_.reference().rows()));
  if (!options_.exact_fallback) return;
  // Anchor candidates: the reference pose's code (a training pose, inside the box), then the
  // box centre; the first whose decoded mesh is exactly collision-free.
  std::vector<Eigen::VectorXf> candidates;
  const MatrixXfR Zr = space_.encode({space_.reference()});
  candidates.push_back(Zr.row(0).transpose());
  candidates.push_back(0.5f * (space_.box().lo + space_.box().hi));
  for (const Eigen::VectorXf& z : candidates) {
    if (!z.allFinite()) continue;
    Vertices m = space_.decode_one(z.data());
    if (!exact_check(exact_, m).colliding) {
      anchor_ = z;
      anchor_mesh_ = std::move(m);
      break;
    }
  }
}

void Resolver::set_anchor(const float* z) {
  const int L = space_.latent_dim();
  if (!z) throw InvalidArgument("resolve: no anchor code");
  const Eigen::Map<const Eigen::VectorXf> a(z, L);
  if (!a.allFinite()) throw InvalidArgument("resolve: the anchor code is not finite");
  Vertices m = space_.decode_one(z);
  if (exact_check(exact_, m).colliding)
    throw InvalidArgument("resolve: the anchor code's mesh self-collides");
  anchor_ = a;
  anchor_mesh_ = std::move(m);
}

double Resolver::exact_bisect(const Eigen::VectorXf& colliding, const Eigen::VectorXf& free,
                              Vertices free_mesh, int steps, ResolveResult& r) const {
  // Invariant: colliding + a (free - colliding) collides, + b is free (exactly checked).
  double a = 0, b = 1;
  Eigen::VectorXf zb = free;
  Vertices mb = std::move(free_mesh);
  for (int k = 0; k < steps; ++k) {
    const double m = 0.5 * (a + b);
    const Eigen::VectorXf zm = colliding + float(m) * (free - colliding);
    Vertices mm = space_.decode_one(zm.data());
    ++r.exact_checks;
    if (exact_check(exact_, mm).colliding) {
      a = m;
    } else {
      b = m;
      zb = zm;
      mb = std::move(mm);
    }
  }
  r.Z = zb;
  r.mesh_after = std::move(mb);
  r.energy_after = 0;
  r.pairs_after = 0;
  r.certified = true;
  return b;
}

ResolveResult Resolver::solve(const float* z_star) const {
  const auto t0 = std::chrono::steady_clock::now();
  const ResolveOptions& options = options_;
  const PoseSpace& space = space_;
  const CollisionDetectorNet& classifier = net_;
  const int L = space.latent_dim();
  if (!z_star) throw InvalidArgument("resolve: no code");
  for (int i = 0; i < L; ++i)
    if (!std::isfinite(z_star[i]))
      throw InvalidArgument("resolve: coordinate " + std::to_string(i) + " of the code is not finite");

  ResolveResult r;
  const Eigen::Map<const Eigen::VectorXf> zs(z_star, L);
  r.mesh_before = space.decode_one(z_star);
  const ExactCheck before = exact_check(exact_, r.mesh_before);
  r.energy_before = before.energy;
  r.pairs_before = before.pairs;

  std::vector<double> x(z_star, z_star + L);
  // Bounds: the latent box the detector was trained on, widened where needed to hold Z*.
  std::vector<double> lo, hi;
  if (options.keep_in_box) {
    lo.resize(L);
    hi.resize(L);
    for (int i = 0; i < L; ++i) {
      lo[i] = std::min(double(space.box().lo[i]), x[i]);
      hi[i] = std::max(double(space.box().hi[i]), x[i]);
    }
  }
  double t = options.threshold;
  for (int round = 1; round <= options.max_rounds; ++round) {
    r.rounds = round;
    r.threshold = t;
    r.iterations += solve_round(r.solver_status, classifier, z_star, x, t, options, lo, hi);
    r.Z.resize(L);
    for (int i = 0; i < L; ++i) r.Z[i] = float(x[i]);
    r.constraint = classifier.probability(r.Z.data());
    r.solver_success = r.constraint <= t;
    r.mesh_after = space.decode_one(r.Z.data());
    const ExactCheck after = exact_check(exact_, r.mesh_after);
    ++r.exact_checks;
    r.energy_after = after.energy;
    r.pairs_after = after.pairs;
    r.certified = !after.colliding;
    if (r.certified) break;
    // The floats of Z are what was decoded and checked: continue from exactly them.
    for (int i = 0; i < L; ++i) x[i] = double(r.Z[i]);
    t = options.min_threshold + 0.5 * (t - options.min_threshold);
  }
  // The paper's success is the optimiser's result, before any fallback or refinement.
  r.round_constraint = r.constraint;
  r.classifier_success = r.constraint <= options.threshold;
  if (!r.certified && options.exact_fallback && has_anchor()) {
    // Bisection on [Z_R, anchor]: Z_R collides, the anchor is free (exactly).
    const Eigen::VectorXf zr = r.Z;
    exact_bisect(zr, anchor_, anchor_mesh_, options.fallback_steps, r);
    r.fallback = true;
  }
  if (r.certified && options.exact_refine) {
    // Pull back towards Z* (which collides) along [Z*, Z]: the free point nearest Z* there.
    const Eigen::VectorXf zc = r.Z;
    r.refine_t = exact_bisect(Eigen::VectorXf(zs), zc, std::move(r.mesh_after), options.refine_steps, r);
  }
  r.constraint = classifier.probability(r.Z.data());
  r.distance = double((r.Z - zs).norm());
  r.milliseconds =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

ResolveResult resolve(const PoseSpace& space, const CollisionDetectorNet& classifier,
                      const SelfCollisionDetector& exact, const float* z_star,
                      const ResolveOptions& options) {
  return Resolver(space, classifier, exact, options).solve(z_star);
}

double gradient_ray_distance(const CollisionDetectorNet& classifier, const float* z_star,
                             double threshold, double max_step, Eigen::VectorXf* z) {
  const int L = classifier.latent_dim();
  const MatrixXfR zs = Eigen::Map<const MatrixXfR>(z_star, 1, L);
  MatrixXfR end;
  const double d = gradient_ray_distances(classifier, zs, threshold, max_step, z ? &end : nullptr)[0];
  if (z && std::isfinite(d)) *z = end.row(0).transpose();
  return d;
}

Eigen::VectorXd gradient_ray_distances(const CollisionDetectorNet& classifier,
                                       const MatrixXfR& Z_star, double threshold, double max_step,
                                       MatrixXfR* Z) {
  const int L = classifier.latent_dim();
  if (Z_star.cols() != L)
    throw InvalidArgument("gradient ray: codes have " + std::to_string(Z_star.cols()) +
                          " columns, expected " + std::to_string(L));
  const Eigen::Index M = Z_star.rows();
  const double inf = std::numeric_limits<double>::infinity();
  Eigen::VectorXd dist = Eigen::VectorXd::Constant(M, inf);
  if (Z) *Z = Z_star;
  if (M == 0) return dist;
  MatrixXfR G;
  const Eigen::VectorXf logit0 = classifier.logits_and_gradients(Z_star, G);  // one pass for both
  // Per row: the bracket [lo, hi] on the step along -g / ||g||; rows not Done still search.
  enum State : char { Bracket, Bisect, Done };
  std::vector<State> state(size_t(M), Bracket);
  std::vector<double> lo(size_t(M), 0), hi(size_t(M), 1e-3);
  std::vector<int> bisections(size_t(M), 0);
  for (Eigen::Index i = 0; i < M; ++i) {
    if (1.0 / (1.0 + std::exp(-double(logit0[i]))) <= threshold) {
      dist[i] = 0, state[size_t(i)] = Done;
      continue;
    }
    const double gn = double(G.row(i).norm());
    if (!(gn > 0)) state[size_t(i)] = Done;  // no direction: infinity
    else G.row(i) /= float(gn);
  }
  auto at = [&](Eigen::Index i, double s) -> Eigen::RowVectorXf { return Z_star.row(i) - float(s) * G.row(i); };
  std::vector<Eigen::Index> rows;
  MatrixXfR pts;
  while (true) {
    rows.clear();
    for (Eigen::Index i = 0; i < M; ++i)
      if (state[size_t(i)] != Done) rows.push_back(i);
    if (rows.empty()) break;
    pts.resize(Eigen::Index(rows.size()), L);
    for (size_t k = 0; k < rows.size(); ++k) {
      const Eigen::Index i = rows[k];
      const size_t u = size_t(i);
      pts.row(Eigen::Index(k)) = at(i, state[u] == Bracket ? hi[u] : 0.5 * (lo[u] + hi[u]));
    }
    const Eigen::VectorXf p = classifier.probabilities(pts);
    for (size_t k = 0; k < rows.size(); ++k) {
      const size_t u = size_t(rows[k]);
      const bool feasible = p[Eigen::Index(k)] <= threshold;
      if (state[u] == Bracket) {
        if (feasible) {
          state[u] = Bisect;
        } else {
          lo[u] = hi[u];
          hi[u] *= 2;
          if (hi[u] > max_step) state[u] = Done;  // never feasible: infinity
        }
      } else {
        (feasible ? hi[u] : lo[u]) = 0.5 * (lo[u] + hi[u]);
        ++bisections[u];
      }
      if (state[u] == Bisect && (bisections[u] >= 60 || !(hi[u] - lo[u] > 1e-7 * hi[u]))) {
        state[u] = Done;
        const Eigen::RowVectorXf e = at(Eigen::Index(rows[k]), hi[u]);
        dist[Eigen::Index(u)] = double((e - Z_star.row(Eigen::Index(u))).norm());
        if (Z) Z->row(Eigen::Index(u)) = e;
      }
    }
  }
  return dist;
}

}  // namespace lcol

namespace lcol {

double descent_path_distance(const CollisionDetectorNet& classifier, const float* z_star,
                             double threshold, double step, int max_steps, Eigen::VectorXf* z) {
  const int L = classifier.latent_dim();
  const Eigen::Map<const Eigen::VectorXf> zs(z_star, L);
  Eigen::VectorXf x = zs, g(L);
  if (classifier.probability(x.data()) <= threshold) {
    if (z) *z = x;
    return 0;
  }
  for (int it = 0; it < max_steps; ++it) {
    classifier.logit_and_gradient(x.data(), g.data());
    const double gn = double(g.norm());
    if (!(gn > 0)) break;
    const Eigen::VectorXf prev = x;
    x -= float(step / gn) * g;
    if (classifier.probability(x.data()) <= threshold) {
      // Bisection on the last step.
      double lo = 0, hi = 1;
      for (int b = 0; b < 40; ++b) {
        const double mid = 0.5 * (lo + hi);
        const Eigen::VectorXf m = prev + float(mid) * (x - prev);
        (classifier.probability(m.data()) <= threshold ? hi : lo) = mid;
      }
      const Eigen::VectorXf end = prev + float(hi) * (x - prev);
      if (z) *z = end;
      return double((end - zs).norm());
    }
  }
  return std::numeric_limits<double>::infinity();
}

}  // namespace lcol
