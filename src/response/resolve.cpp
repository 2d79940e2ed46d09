#include "response/resolve.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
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

ResolveMetric parse_resolve_metric(const std::string& name) {
  if (name == "latent") return ResolveMetric::Latent;
  if (name == "mesh") return ResolveMetric::Mesh;
  throw InvalidArgument("unknown response metric '" + name + "' (expected latent or mesh)");
}

std::string to_string(ResolveMetric m) { return m == ResolveMetric::Latent ? "latent" : "mesh"; }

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
  // The mesh metric's change of variables: the solver's variables are y, x = z* + T y
  // (nullptr: the solver's variables are x itself, the latent metric).
  const Eigen::MatrixXd* T = nullptr;
  const std::vector<double>* lo = nullptr;  // the box in x (with T only)
  const std::vector<double>* hi = nullptr;
  int L = 0;
  double bound = 0;      // logit bound used by the solver (limit - margin)
  double limit = 0;      // logit of the round's probability bound
  int evals = 0, max_evals = 0;
  nlopt::opt* opt = nullptr;
  std::vector<float> zf, gf;
  Eigen::VectorXd xv;  // x of the latest y (with T)
  // Best point seen with p <= threshold (by the objective), in x.
  bool have_feasible = false;
  double best_f = std::numeric_limits<double>::infinity();
  std::vector<double> best_x;
};

// The objective of the solver's variables u and its gradient: ||u - z*||^2 (latent metric,
// summed in order) or ||y||^2 (mesh metric, u = y).
double squared_distance(const RoundState& s, const double* u, double* grad) {
  double f = 0;
  for (int i = 0; i < s.L; ++i) {
    const double d = s.T ? u[i] : u[i] - double(s.z_star[i]);
    f += d * d;
    if (grad) grad[i] = 2 * d;
  }
  return f;
}

// x of the solver's variables u (with T: z* + T u, kept in s.xv).
const double* point(RoundState& s, const double* u) {
  if (!s.T) return u;
  const Eigen::Map<const Eigen::VectorXd> y(u, s.L);
  s.xv = *s.T * y;
  for (int i = 0; i < s.L; ++i) s.xv[i] += double(s.z_star[i]);
  return s.xv.data();
}

double objective(unsigned, const double* u, double* grad, void* data) {
  return squared_distance(*static_cast<const RoundState*>(data), u, grad);
}

double constraint(unsigned n, const double* u, double* grad, void* data) {
  auto* s = static_cast<RoundState*>(data);
  const double* x = point(*s, u);
  for (unsigned i = 0; i < n; ++i) s->zf[i] = float(x[i]);
  const double l = s->net->logit_and_gradient(s->zf.data(), s->gf.data());
  ++s->evals;
  if (grad) {
    if (s->T) {  // d/dy = T^T d/dx
      const Eigen::VectorXd gx = Eigen::Map<const Eigen::VectorXf>(s->gf.data(), n).cast<double>();
      Eigen::Map<Eigen::VectorXd>(grad, n) = s->T->transpose() * gx;
    } else {
      for (unsigned i = 0; i < n; ++i) grad[i] = double(s->gf[i]);
    }
  }
  if (l <= s->limit) {
    const double f = squared_distance(*s, u, nullptr);
    if (f < s->best_f) {
      s->have_feasible = true;
      s->best_f = f;
      s->best_x.assign(x, x + n);
    }
  }
  if (s->evals >= s->max_evals && s->opt) s->opt->force_stop();
  return l - s->bound;
}

// With T, the box lo <= z* + T y <= hi as 2n linear constraints (x - hi, lo - x).
void box_constraints(unsigned /*m = 2n*/, double* result, unsigned n, const double* u,
                     double* grad, void* data) {
  auto* s = static_cast<RoundState*>(data);
  const double* x = point(*s, u);
  for (unsigned i = 0; i < n; ++i) {
    result[i] = x[i] - (*s->hi)[i];
    result[n + i] = (*s->lo)[i] - x[i];
  }
  if (grad)
    for (unsigned i = 0; i < n; ++i)
      for (unsigned j = 0; j < n; ++j) {
        grad[i * n + j] = (*s->T)(i, j);
        grad[(n + i) * n + j] = -(*s->T)(i, j);
      }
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
  if (o.push_iterations < 1 || o.push_iterations > 100) bad("push_iterations must be in 1..100");
  if (o.push_bisect_steps < 0 || o.push_bisect_steps > 60) bad("push_bisect_steps must be in 0..60");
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

// The mesh metric's change of variables, factored once per pose: G = C C^T (Cholesky), the
// solver's variables y = U (x - z*) with U = C^T, and x = z* + T y with T = U^-1. In y the
// objective is ||y||^2, which SLSQP's quasi-Newton model fits at once (in x, G's spread of
// eigenvalues cost it twice the evaluations: SCAPE median 88 against 44).
struct Whitening {
  Eigen::LLT<Eigen::MatrixXd> llt;  // U = llt.matrixU()
  Eigen::MatrixXd T;
};

// Empty when the factorisation fails (G is positive definite by construction).
std::optional<Whitening> whitening(const Eigen::MatrixXd& G) {
  Whitening w{Eigen::LLT<Eigen::MatrixXd>(G), {}};
  if (w.llt.info() != Eigen::Success) return std::nullopt;
  w.T = w.llt.matrixU().solve(Eigen::MatrixXd::Identity(G.rows(), G.cols()));
  return w;
}

// One constrained solve from x (in place); returns the evaluations used. w: the mesh
// metric's whitening (nullptr: the latent metric).
int solve_round(std::string& status, const CollisionDetectorNet& net, const float* z_star,
                const Whitening* w, std::vector<double>& x, double threshold,
                const ResolveOptions& o, const std::vector<double>& lo, const std::vector<double>& hi) {
  const unsigned n = unsigned(x.size());
  RoundState s;
  s.net = &net;
  s.z_star = z_star;
  if (w) {
    s.T = &w->T;
    s.lo = &lo;
    s.hi = &hi;
    Eigen::VectorXd d = Eigen::Map<const Eigen::VectorXd>(x.data(), n);
    for (unsigned i = 0; i < n; ++i) d[i] -= double(z_star[i]);
    const Eigen::VectorXd y = w->llt.matrixU() * d;
    x.assign(y.data(), y.data() + n);
  }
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
    if (s.T) {
      opt.add_inequality_mconstraint(box_constraints, &s,
                                     std::vector<double>(2 * n, o.constraint_tolerance));
    } else {
      opt.set_lower_bounds(lo);
      opt.set_upper_bounds(hi);
    }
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
  if (s.T) {
    const double* xp = point(s, x.data());
    x.assign(xp, xp + n);
    // The box, exactly (the linear constraints hold to their tolerance).
    if (!lo.empty())
      for (unsigned i = 0; i < n; ++i) x[i] = std::clamp(x[i], lo[i], hi[i]);
  }
  // Prefer the returned point when it is feasible, else the nearest feasible point seen.
  std::vector<float> zf(n);
  for (unsigned i = 0; i < n; ++i) zf[i] = float(x[i]);
  const double p = net.probability(zf.data());
  if (!(p <= threshold) && s.have_feasible) x = s.best_x;
  return s.evals;
}

}  // namespace

double mean_displacement(const Vertices& a, const Vertices& b) {
  if (a.rows() == 0) return 0;
  return (a - b).rowwise().norm().mean();
}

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
  const BilevelEmbedding& emb = space_.embedding();
  z0_ = emb.z0();
  z2_ = emb.z2();
  if (z0_ < 1 || z0_ + z0_ * z2_ != L)
    throw TopologyError("resolve: the embedding's " + std::to_string(z0_) + " domains of " +
                        std::to_string(z2_) + " do not make its " + std::to_string(L) +
                        " latent numbers");
  {
    const MatrixXfR M = emb.attention();  // z0 x #V
    const Faces& F = space_.faces();
    face_attention_.resize(z0_, F.rows());
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int k = 0; k < z0_; ++k)
        face_attention_(k, f) =
            (double(M(k, F(f, 0))) + double(M(k, F(f, 1))) + double(M(k, F(f, 2)))) / 3.0;
  }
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

Vertices Resolver::decoded(const float* z, const Vertices* R) const {
  Vertices m = space_.decode_one(z);
  if (R) m += *R;
  return m;
}

Eigen::MatrixXd Resolver::decode_jacobian(const Eigen::VectorXf& z, const Vertices& V, const Vertices* R) const {
  // Forward differences of decode at z, steps of 1e-3 of the box's width per coordinate, the
  // L stepped codes decoded as one batch (in parallel; each row's mesh is the one decode_one
  // gives).
  const int L = space_.latent_dim();
  const Eigen::Index n = V.size();
  MatrixXfR Zs(L, L);
  for (int j = 0; j < L; ++j) {
    Zs.row(j) = z.transpose();
    Zs(j, j) += 1e-3f * std::max(space_.box().hi[j] - space_.box().lo[j], 1e-6f);
  }
  std::vector<Vertices> Vs = space_.decode(Zs);
  if (R)
    for (Vertices& m : Vs) m += *R;
  Eigen::MatrixXd J(n, L);
  for (int j = 0; j < L; ++j) {
    const double hd = double(Zs(j, j)) - double(z[j]);  // the step the floats took
    J.col(j) = (Eigen::Map<const Eigen::VectorXd>(Vs[size_t(j)].data(), n) -
                Eigen::Map<const Eigen::VectorXd>(V.data(), n)) / hd;
  }
  return J;
}

Eigen::MatrixXd Resolver::mesh_metric(const Eigen::VectorXf& z, const Vertices& V, const Vertices* R) const {
  const int L = space_.latent_dim();
  const Eigen::MatrixXd J = decode_jacobian(z, V, R);
  Eigen::MatrixXd G = J.transpose() * J;
  // J^T J scaled to a mean eigenvalue of 1, plus the identity (the latent metric, of the same
  // size): the linearisation holds near Z* only, and without the second term the solve runs
  // far along the directions that barely move the mesh at first order (SCAPE: ||Z - Z*|| 9x
  // the latent metric's, 64% of the poses then left to the exact fallback).
  const double tr = G.trace();
  if (!(tr > 0) || !std::isfinite(tr)) return Eigen::MatrixXd::Identity(L, L);
  G *= double(L) / tr;
  G.diagonal().array() += 1.0;
  return G;
}

bool Resolver::push(const Eigen::VectorXf& zr, Vertices V, const std::vector<double>& lo,
                    const std::vector<double>& hi, Eigen::VectorXf& z_out, Vertices& mesh_out,
                    ResolveResult& r, const Vertices* R) const {
  const int L = space_.latent_dim();
  const Eigen::MatrixXd J = decode_jacobian(zr, V, R);
  Eigen::MatrixXd A = J.transpose() * J;
  const double tr = A.trace();
  if (!(tr > 0) || !std::isfinite(tr)) return false;  // decode does not move: nothing to follow
  A.diagonal().array() += 1e-6 * tr / L;
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
  if (ldlt.info() != Eigen::Success) return false;
  auto clamp = [&](Eigen::VectorXf x) {
    if (!lo.empty())
      for (int i = 0; i < L; ++i) x[i] = float(std::clamp(double(x[i]), lo[i], hi[i]));
    return x;
  };
  Eigen::VectorXf z = zr;
  PushField field = exact_push_field(exact_, V);
  ++r.exact_checks;
  for (int it = 0; it < options_.push_iterations && field.colliding; ++it) {
    const Eigen::VectorXd rhs =
        J.transpose() * Eigen::Map<const Eigen::VectorXd>(field.D.data(), field.D.size());
    const Eigen::VectorXf dz = ldlt.solve(rhs).cast<float>();
    if (!dz.allFinite() || dz.squaredNorm() == 0) return false;
    // Along the ray z + s dz (clamped): s = 1, 2, 4, ... until free, or until the exact
    // energy has not fallen below the ray's best for two steps running.
    double prev = 0, best_energy = field.energy;
    Eigen::VectorXf best_z = z;
    Vertices best_V;
    PushField best_field;
    int worse = 0;
    for (double step = 1; step <= 65536; step *= 2) {
      const Eigen::VectorXf zt = clamp(z + float(step) * dz);
      Vertices Vt = decoded(zt.data(), R);
      PushField ft = exact_push_field(exact_, Vt);
      ++r.exact_checks;
      if (!ft.colliding) {
        // Bisect [prev, step] (prev's point collides) with yes / no checks.
        Eigen::VectorXf zb = zt;
        bisect_path([&](double t) { return clamp(z + float(t) * dz); }, prev, step,
                    options_.push_bisect_steps, zb, Vt, r, R);
        z_out = zb;
        mesh_out = std::move(Vt);
        return true;
      }
      if (ft.energy < best_energy) {
        best_energy = ft.energy;
        best_z = zt;
        best_V = std::move(Vt);
        best_field = std::move(ft);
        worse = 0;
      } else if (++worse >= 2) {
        break;
      }
      prev = step;
    }
    if (best_V.rows() == 0) return false;  // no point of the ray lowered the energy
    z = best_z;
    field = std::move(best_field);
  }
  return false;
}

Eigen::VectorXd Resolver::involvement(const std::vector<int>& faces) const {
  Eigen::VectorXd w = Eigen::VectorXd::Zero(z0_);
  for (const int f : faces) w += face_attention_.col(f);
  return w;
}

void Resolver::copy_block(int k, const Eigen::VectorXf& from, Eigen::VectorXf& to) const {
  to[k] = from[k];
  to.segment(z0_ + k * z2_, z2_) = from.segment(z0_ + k * z2_, z2_);
}

void Resolver::fallback(const Eigen::VectorXf& zr, std::vector<int> faces, const Eigen::VectorXf& anchor,
                        const Vertices& anchor_mesh, ResolveResult& r, const Vertices* R) const {
  r.fallback = true;
  if (options_.local_fallback) {
    std::vector<char> moved(static_cast<size_t>(z0_), 0);
    Eigen::VectorXf zs = zr;
    for (int n = 1; n < z0_; ++n) {
      const Eigen::VectorXd w = involvement(faces);
      int best = -1;
      for (int k = 0; k < z0_; ++k)
        if (!moved[size_t(k)] && (best < 0 || w[k] > w[best])) best = k;
      moved[size_t(best)] = 1;
      copy_block(best, anchor, zs);
      Vertices m = decoded(zs.data(), R);
      ++r.exact_checks;
      faces = exact_colliding_faces(exact_, m);
      if (faces.empty()) {
        r.fallback_domains = n;
        exact_bisect(zr, zs, std::move(m), options_.fallback_steps, r, R);
        return;
      }
    }
  }
  // Every domain (or the local search off): the whole segment to the anchor.
  r.fallback_domains = z0_;
  exact_bisect(zr, anchor, anchor_mesh, options_.fallback_steps, r, R);
}

double Resolver::bisect_path(const std::function<Eigen::VectorXf(double)>& path, double a,
                             double b, int steps, Eigen::VectorXf& zb, Vertices& mb,
                             ResolveResult& r, const Vertices* R) const {
  // Invariant: path(a) collides, path(b) = zb is free (exactly checked; mb its mesh).
  for (int k = 0; k < steps; ++k) {
    const double m = 0.5 * (a + b);
    const Eigen::VectorXf zm = path(m);
    Vertices mm = decoded(zm.data(), R);
    ++r.exact_checks;
    if (exact_collides(exact_, mm)) {
      a = m;
    } else {
      b = m;
      zb = zm;
      mb = std::move(mm);
    }
  }
  return b;
}

double Resolver::exact_bisect(const Eigen::VectorXf& colliding, const Eigen::VectorXf& free,
                              Vertices free_mesh, int steps, ResolveResult& r, const Vertices* R) const {
  Eigen::VectorXf zb = free;
  Vertices mb = std::move(free_mesh);
  const double b = bisect_path(
      [&](double t) { return Eigen::VectorXf(colliding + float(t) * (free - colliding)); }, 0, 1,
      steps, zb, mb, r, R);
  r.Z = zb;
  r.mesh_after = std::move(mb);
  r.energy_after = 0;
  r.pairs_after = 0;
  r.certified = true;
  return b;
}

ResolveResult Resolver::as_is(const float* z_star, Vertices mesh) const {
  const int L = space_.latent_dim();
  ResolveResult r;
  r.Z = Eigen::Map<const Eigen::VectorXf>(z_star, L);
  r.mesh_before = std::move(mesh);
  r.mesh_after = r.mesh_before;
  r.certified = true;
  r.solver_status = "free_start";
  // The classifier's figures judge the start, which is also the final point.
  r.constraint = r.round_constraint = net_.probability(z_star);
  r.threshold = options_.threshold;
  r.solver_success = r.classifier_success = r.constraint <= options_.threshold;
  return r;
}

ResolveResult Resolver::solve(const float* z_star, const Vertices* residual, const float* given_anchor) const {
  const auto t0 = std::chrono::steady_clock::now();
  const ResolveOptions& options = options_;
  const PoseSpace& space = space_;
  const CollisionDetectorNet& classifier = net_;
  const int L = space.latent_dim();
  if (!z_star) throw InvalidArgument("resolve: no code");
  for (int i = 0; i < L; ++i)
    if (!std::isfinite(z_star[i]))
      throw InvalidArgument("resolve: coordinate " + std::to_string(i) + " of the code is not finite");

  if (given_anchor)
    for (int i = 0; i < L; ++i)
      if (!std::isfinite(given_anchor[i]))
        throw InvalidArgument("resolve: coordinate " + std::to_string(i) + " of the anchor is not finite");
  const Vertices* R = residual;
  if (R && (R->rows() != space.reference().rows() || !R->allFinite()))
    throw InvalidArgument("resolve: the residual has " + std::to_string(R->rows()) +
                          " rows or a non-finite value; expected " +
                          std::to_string(space.reference().rows()) + " finite rows");
  ResolveResult r;
  const Eigen::Map<const Eigen::VectorXf> zs(z_star, L);
  r.mesh_before = decoded(z_star, R);
  const ExactCheck before = exact_check(exact_, r.mesh_before);
  r.energy_before = before.energy;
  r.pairs_before = before.pairs;
  if (!before.colliding) {
    // Nothing to resolve: the start is its own answer (certified, not moved).
    ResolveResult f = as_is(z_star, std::move(r.mesh_before));
    f.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    return f;
  }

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
  std::optional<Whitening> white;  // the mesh metric at Z*, factored (options.metric == Mesh)
  if (options.metric == ResolveMetric::Mesh) white = whitening(mesh_metric(zs, r.mesh_before, R));
  std::vector<int> faces_after;  // the colliding faces of the last round's point
  double t = options.threshold;
  for (int round = 1; round <= options.max_rounds; ++round) {
    r.rounds = round;
    r.threshold = t;
    r.iterations += solve_round(r.solver_status, classifier, z_star, white ? &*white : nullptr, x,
                                t, options, lo, hi);
    r.Z.resize(L);
    for (int i = 0; i < L; ++i) r.Z[i] = float(x[i]);
    r.constraint = classifier.probability(r.Z.data());
    r.solver_success = r.constraint <= t;
    r.mesh_after = decoded(r.Z.data(), R);
    ExactCheck after = exact_check(exact_, r.mesh_after);
    ++r.exact_checks;
    r.energy_after = after.energy;
    r.pairs_after = after.pairs;
    r.certified = !after.colliding;
    faces_after = std::move(after.faces);
    if (r.certified) break;
    // The floats of Z are what was decoded and checked: continue from exactly them.
    for (int i = 0; i < L; ++i) x[i] = double(r.Z[i]);
    t = options.min_threshold + 0.5 * (t - options.min_threshold);
  }
  // The paper's success is the optimiser's result, before any fallback or refinement.
  r.round_constraint = r.constraint;
  r.classifier_success = r.constraint <= options.threshold;
  // Pull back towards Z* (which collides) along [Z*, Z]: the free point nearest Z* there.
  auto refine = [&](ResolveResult& c) {
    if (!c.certified || !options.exact_refine) return;
    const Eigen::VectorXf zc = c.Z;
    c.refine_t = exact_bisect(Eigen::VectorXf(zs), zc, std::move(c.mesh_after), options.refine_steps, c, R);
  };
  if (!r.certified && options.exact_fallback) {
    const Eigen::VectorXf zr = r.Z;  // Z_R, colliding
    std::optional<ResolveResult> pushed;
    if (options.push_fallback) {
      ResolveResult p = r;
      p.exact_checks = 0;
      Eigen::VectorXf zp;
      Vertices mp;
      if (push(zr, r.mesh_after, lo, hi, zp, mp, p, R)) {
        p.Z = zp;
        p.mesh_after = std::move(mp);
        p.energy_after = 0;
        p.pairs_after = 0;
        p.certified = true;
        p.fallback = true;
        p.pushed = true;
        refine(p);
      }
      pushed = std::move(p);
    }
    // The anchor's mesh as this solve sees it (with the residual: checked, once per solve);
    // the given anchor first, when it is free.
    std::optional<Vertices> anchor_mesh;
    Eigen::VectorXf anchor = anchor_;
    if (given_anchor) {
      Vertices a = decoded(given_anchor, R);
      ++r.exact_checks;
      if (!exact_collides(exact_, a)) {
        anchor = Eigen::Map<const Eigen::VectorXf>(given_anchor, L);
        anchor_mesh = std::move(a);
        r.given_anchor = true;
      }
    }
    if (!anchor_mesh && has_anchor()) {
      if (!R) {
        anchor_mesh = anchor_mesh_;
      } else {
        Vertices a = anchor_mesh_ + *R;
        ++r.exact_checks;
        if (!exact_collides(exact_, a)) anchor_mesh = std::move(a);
      }
    }
    if (anchor_mesh) {
      // Bisection towards the anchor (exactly free) from Z_R (colliding).
      fallback(zr, std::move(faces_after), anchor, *anchor_mesh, r, R);
      refine(r);
    }
    if (pushed) {
      r.exact_checks += pushed->exact_checks;
      if (pushed->certified &&
          (!r.certified || mean_displacement(pushed->mesh_after, r.mesh_before) <
                               mean_displacement(r.mesh_after, r.mesh_before))) {
        const int checks = r.exact_checks, domains = r.fallback_domains;
        const bool given = r.given_anchor;
        r = std::move(*pushed);
        r.exact_checks = checks;
        r.fallback_domains = domains;
        r.given_anchor = given;
      }
    }
  } else {
    refine(r);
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
