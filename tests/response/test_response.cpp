// Collision response on a tiny tube pose space and a small detector trained in memory on
// labels of the exact detector: the response reaches the classifier bound, certified means
// collision-free by an independent exact check, failures say so, the solution is no farther
// than a gradient-ray baseline, results are deterministic, and bad input gives typed errors
// (and one-line CLI errors).
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iterator>
#include <tuple>
#include <nlohmann/json.hpp>

#include "../common/cli.h"
#include "../common/temp_dir.h"
#include "../common/tube_model.h"
#include "exact_reference.h"
#include "mesh/output_lock.h"
#include "mesh/errors.h"
#include "mesh/io.h"
#include "nn/detector.h"
#include "nn/pose_space.h"
#include "response/exact.h"
#include "response/keep_detail.h"
#include "response/resolve.h"
#include "response/sequence.h"

using namespace lcol;
namespace fs = std::filesystem;

namespace {

std::string temp(const std::string& name) { return test::fresh_temp_dir("response_" + name); }

// The pinched tube family of the dataset tests: many decoded box samples turn inside out.
struct World {
  std::unique_ptr<PoseSpace> space;
  std::unique_ptr<CollisionDetectorNet> net;
  std::shared_ptr<const SelfCollisionDetector> exact;
  std::vector<Vertices> poses;
  MatrixXfR colliding;  // box codes the classifier calls colliding that truly collide
  std::string model_dir, detector_path;
};

const World& world() {
  static const World w = [] {
    World w;
    test::TubeModel tube = test::tube_model();
    w.poses = tube.family.poses;
    w.space = std::make_unique<PoseSpace>(std::move(tube.space));
    w.exact = make_exact_detector(w.space->faces(), w.space->reference());
    // Labelled box samples (what `augment` writes), then a small detector.
    const int M = 800;
    LabelledSamples s;
    s.zall = w.space->box().sample(11, 0, M);
    const std::vector<Vertices> meshes = w.space->decode(s.zall);
    const Eigen::MatrixXd A = w.space->embedding().attention().cast<double>();
    s.domain_energy.resize(M, A.rows());
    s.energy.resize(M);
    s.pairs.resize(M);
    s.colliding.resize(M);
    for (int i = 0; i < M; ++i) {
      const ExactCheck c = exact_check(*w.exact, meshes[i]);
      s.energy[i] = c.energy;
      s.pairs[i] = c.pairs;
      s.colliding[i] = c.colliding;
      if (c.colliding)
        s.domain_energy.row(i) =
            (A * test::brute_force_vertex_energy(meshes[i], w.space->faces())).cast<float>().transpose();
      else
        s.domain_energy.row(i).setZero();
    }
    DetectorNetOptions d;
    d.cse_hidden = {64, 32, 32};
    d.cp_hidden = {64, 32, 32, 16};
    d.classifier_hidden = {16, 16};
    d.epochs = 60;
    d.lr = 3e-3;
    d.activation = Activation::SiLU;  // smooth, for the SQP solver (relu works too)
    w.net = std::make_unique<CollisionDetectorNet>(CollisionDetectorNet::train(s, 3, d));
    // Starts: fresh box codes (another seed), the paper's protocol.
    const MatrixXfR cand = w.space->box().sample(12, 0, 200);
    const std::vector<Vertices> cm = w.space->decode(cand);
    std::vector<int> keep;
    for (int i = 0; i < cand.rows() && keep.size() < 8; ++i)
      if (w.net->probability(cand.row(i).data()) > 0.5 && exact_check(*w.exact, cm[i]).colliding)
        keep.push_back(i);
    w.colliding.resize(Eigen::Index(keep.size()), cand.cols());
    for (size_t j = 0; j < keep.size(); ++j) w.colliding.row(Eigen::Index(j)) = cand.row(keep[j]);
    w.model_dir = temp("model");
    w.space->save(w.model_dir);
    w.detector_path = w.model_dir + "/detector.pt";
    w.net->save(w.detector_path);
    const DetectorEvaluation ev = evaluate(*w.net, s, w.net->validation_indices());
    std::printf("tube world: L = %d, %d/%d training samples colliding, classify %.3f on them, "
                "%zu colliding starts\n",
                w.space->latent_dim(), int(s.colliding.cast<int>().sum()), M, ev.classify,
                keep.size());
    return w;
  }();
  return w;
}

Vertices decode(const Eigen::VectorXf& z) {
  MatrixXfR Z(1, z.size());
  Z.row(0) = z.transpose();
  return world().space->decode(Z)[0];
}

ResolveResult run(int i, const ResolveOptions& o = {}) {
  const World& w = world();
  return resolve(*w.space, *w.net, *w.exact, w.colliding.row(i).data(), o);
}

// z = from + t (to - from) with t in (0, 1] a multiple of 2^-steps: the free end of a
// bisection of `steps` checks on the segment from `from` (colliding) to `to` (free).
void expect_bisected_towards(const Eigen::VectorXf& z, const Eigen::VectorXf& from, const Eigen::VectorXf& to,
                             int steps) {
  const Eigen::VectorXf d = to - from;
  const double t = double((z - from).dot(d) / d.squaredNorm());
  EXPECT_GT(t, 0);
  EXPECT_LE(t, 1 + 1e-6);
  EXPECT_LT((z - (from + float(t) * d)).norm(), 1e-4 * (1 + d.norm()));
  const double k = t * double(1 << steps);
  EXPECT_NEAR(k, std::round(k), 1e-2);
}

using lcol::test::CmdResult;
using lcol::test::expect_one_line_error;
CmdResult cli(const std::string& args) { return lcol::test::run_cli(args); }

nlohmann::json read_json(const std::string& path) {
  std::ifstream f(path);
  nlohmann::json js;
  f >> js;
  return js;
}

}  // namespace

TEST(Resolve, LogitAndGradientMatchTheProbability) {
  const World& w = world();
  const int L = w.space->latent_dim();
  for (int i = 0; i < w.colliding.rows(); ++i) {
    Eigen::VectorXf z = w.colliding.row(i).transpose(), gl(L), gp(L);
    const double l = w.net->logit_and_gradient(z.data(), gl.data());
    const double p = w.net->probability_and_gradient(z.data(), gp.data());
    EXPECT_NEAR(1 / (1 + std::exp(-l)), p, 1e-6);
    // d p = p (1 - p) d logit, where p is not saturated.
    if (p < 0.999) {
      EXPECT_LT((gp - float(p * (1 - p)) * gl).norm(), 1e-4 * (1 + gp.norm()));
    }
    // Central differences of the logit (from the probability where it is not saturated).
    for (int k = 0; k < L; ++k) {
      const float h = 1e-2f;
      Eigen::VectorXf a = z, b = z, g(L);
      a[k] += h;
      b[k] -= h;
      const double fd = (w.net->logit_and_gradient(a.data(), g.data()) -
                         w.net->logit_and_gradient(b.data(), g.data())) / (2 * h);
      EXPECT_NEAR(fd, gl[k], 2e-2 * (1 + std::abs(fd))) << "start " << i << " coordinate " << k;
    }
  }
}

TEST(Resolve, ReachesTheClassifierBoundAndCertifies) {
  const World& w = world();
  ASSERT_GE(w.colliding.rows(), 4);
  int solved = 0, certified = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const ResolveResult r = run(i);
    std::printf("start %d: p %.3f -> %.3f (bound %.3f; %.3f after refinement t = %.3g), "
                "certified %d, fallback %d, rounds %d, %d evals, distance %.3g, energy %.3g -> "
                "%.3g, %.1f ms\n",
                i, w.net->probability(w.colliding.row(i).data()), r.round_constraint, r.threshold,
                r.constraint, r.refine_t, r.certified, r.fallback,
                r.rounds, r.iterations, r.distance, r.energy_before, r.energy_after,
                r.milliseconds);
    EXPECT_GT(r.energy_before, 0);
    EXPECT_GE(r.rounds, 1);
    EXPECT_LE(r.rounds, ResolveOptions{}.max_rounds);
    EXPECT_GT(r.iterations, 0);
    EXPECT_NEAR(r.constraint, w.net->probability(r.Z.data()), 1e-7);
    EXPECT_NEAR(r.distance, (r.Z - w.colliding.row(i).transpose()).norm(), 1e-5);
    EXPECT_EQ(r.solver_success, r.round_constraint <= r.threshold);
    EXPECT_EQ(r.classifier_success, r.round_constraint <= 0.5);
    EXPECT_FALSE(r.solver_status.empty());
    EXPECT_LE(r.threshold, 0.5);
    EXPECT_GE(r.threshold, 0.05);
    if (r.solver_success) {
      EXPECT_LE(r.round_constraint, 0.5);
    }
    // An anchor exists on the tube (its reference pose is free), so every pose is certified.
    EXPECT_TRUE(r.certified) << "start " << i;
    if (r.certified) {
      EXPECT_EQ(r.energy_after, 0);
      EXPECT_EQ(r.pairs_after, 0);
    }
    // keep_in_box (default): every coordinate stays in the latent box, widened to hold Z*.
    const float* zs = w.colliding.row(i).data();
    for (int k = 0; k < int(r.Z.size()); ++k) {
      EXPECT_GE(r.Z[k], std::min(w.space->box().lo[k], zs[k]) - 1e-6f) << "start " << i;
      EXPECT_LE(r.Z[k], std::max(w.space->box().hi[k], zs[k]) + 1e-6f) << "start " << i;
    }
    solved += r.solver_success;
    certified += r.certified;
  }
  // Most starts end under their bound and exactly collision-free (a tiny classifier can
  // send the tighter rounds far away; those are reported, see the other tests).
  EXPECT_GE(2 * solved, w.colliding.rows());
  EXPECT_GE(2 * certified, w.colliding.rows());
}

TEST(Resolve, CertifiedMeansCollisionFreeByAnIndependentCheck) {
  const World& w = world();
  for (int i = 0; i < w.colliding.rows(); ++i) {
    ResolveOptions o;
    o.max_rounds = 1 + i % 3;  // some results fail on purpose
    const ResolveResult r = run(i, o);
    const Vertices V = decode(r.Z);
    EXPECT_TRUE(V.isApprox(r.mesh_after, 0)) << i;
    EXPECT_TRUE(decode(w.colliding.row(i).transpose()) == r.mesh_before) << i;
    const int pairs = test::brute_force_pairs(V, w.space->faces());
    EXPECT_EQ(r.certified, pairs == 0) << "start " << i;
    EXPECT_EQ(r.pairs_after, pairs) << "start " << i;
  }
}

TEST(Resolve, FailureIsReportedNotHidden) {
  // One classifier evaluation per round cannot reach the bound from deep inside: the
  // result must say it failed.
  ResolveOptions o;
  o.max_iterations = 1;
  o.max_rounds = 2;
  o.exact_fallback = false;
  int failed = 0;
  for (int i = 0; i < world().colliding.rows(); ++i) {
    const ResolveResult r = run(i, o);
    EXPECT_LE(r.iterations, 2);
    if (!r.certified) {
      ++failed;
      EXPECT_GT(r.pairs_after, 0);
      EXPECT_GT(test::brute_force_pairs(decode(r.Z), world().space->faces()), 0);
    }
  }
  EXPECT_GE(failed, 1);
  // A bound near 1 that the rounds may not tighten much: feasible for the classifier yet
  // still colliding is reported as certified = false with solver_success = true.
  o = {};
  o.threshold = 0.999;
  o.min_threshold = 0.999;
  o.max_rounds = 1;
  o.exact_fallback = false;
  for (int i = 0; i < world().colliding.rows(); ++i) {
    const ResolveResult r = run(i, o);
    EXPECT_EQ(r.certified, test::brute_force_pairs(decode(r.Z), world().space->faces()) == 0);
    EXPECT_EQ(r.solver_success, r.constraint <= 0.999);
  }
}

TEST(Resolve, ExactFallbackCertifiesOnTheSegmentToTheAnchor) {
  const World& w = world();
  const Resolver resolver(*w.space, *w.net, *w.exact);
  ASSERT_TRUE(resolver.has_anchor());
  // The anchor decodes to a collision-free mesh (independent brute-force check).
  EXPECT_EQ(test::brute_force_pairs(decode(resolver.anchor()), w.space->faces()), 0);
  // Rounds that cannot succeed (one evaluation from deep inside): without the fallback they
  // fail; with it the same rounds end on the segment to the anchor, exactly collision-free.
  ResolveOptions o;
  o.max_iterations = 1;
  o.max_rounds = 1;
  o.exact_refine = false;     // the refinement has its own test
  o.local_fallback = false;   // so has the local fallback (the whole segment here)
  o.push_fallback = false;    // and the push fallback
  ResolveOptions off = o;
  off.exact_fallback = false;
  const Resolver with(*w.space, *w.net, *w.exact, o), without(*w.space, *w.net, *w.exact, off);
  int fell_back = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const ResolveResult a = with.solve(w.colliding.row(i).data());
    const ResolveResult b = without.solve(w.colliding.row(i).data());
    EXPECT_TRUE(a.certified) << i;
    EXPECT_EQ(test::brute_force_pairs(decode(a.Z), w.space->faces()), 0) << i;
    EXPECT_EQ(a.fallback, !b.certified) << i;
    EXPECT_EQ(a.iterations, b.iterations) << i;
    EXPECT_EQ(a.classifier_success, b.classifier_success) << i;
    if (!a.fallback) {
      EXPECT_EQ(a.Z, b.Z) << i;
      continue;
    }
    ++fell_back;
    EXPECT_EQ(a.fallback_domains, w.space->embedding().z0()) << i;
    EXPECT_EQ(b.fallback_domains, 0) << i;
    EXPECT_EQ(a.exact_checks, b.exact_checks + o.fallback_steps) << i;
    // Z = Z_R + t (anchor - Z_R), t in (0, 1], and t a multiple of 2^-steps.
    {
      SCOPED_TRACE(i);
      expect_bisected_towards(a.Z, b.Z, resolver.anchor(), o.fallback_steps);
    }
    EXPECT_EQ(a.energy_after, 0);
    EXPECT_EQ(a.pairs_after, 0);
  }
  EXPECT_GE(fell_back, 1);
  // A user anchor must be exactly free.
  Resolver r2(*w.space, *w.net, *w.exact, o);
  EXPECT_THROW(r2.set_anchor(w.colliding.row(0).data()), InvalidArgument);
  Eigen::VectorXf nan = resolver.anchor();
  nan[0] = std::nanf("");
  EXPECT_THROW(r2.set_anchor(nan.data()), InvalidArgument);
  r2.set_anchor(resolver.anchor().data());
  EXPECT_EQ(r2.anchor(), resolver.anchor());
}

// solve()'s anchor argument (resolve --sequence passes the previous frame's answer): when its
// mesh is free it takes the Resolver's anchor's place, so the fallback ends on the segment
// to it; when its mesh collides the Resolver's own anchor serves, as without it. Either way
// its check is one exact check more; a non-finite anchor is an error.
TEST(Resolve, GivenAnchorTakesTheAnchorsPlaceWhenItsMeshIsFree) {
  const World& w = world();
  ResolveOptions o;
  o.max_iterations = 1;
  o.max_rounds = 1;
  o.exact_refine = false;
  o.local_fallback = false;
  o.push_fallback = false;
  ResolveOptions off = o;
  off.exact_fallback = false;
  const Resolver with(*w.space, *w.net, *w.exact, o), without(*w.space, *w.net, *w.exact, off);
  // A free code other than the Resolver's anchor (brute-force checked).
  const MatrixXfR cand = w.space->box().sample(31, 0, 200);
  Eigen::VectorXf given;
  for (Eigen::Index i = 0; i < cand.rows() && given.size() == 0; ++i)
    if (test::brute_force_pairs(decode(cand.row(i).transpose()), w.space->faces()) == 0)
      given = cand.row(i).transpose();
  ASSERT_GT(given.size(), 0);
  ASSERT_GT((given - with.anchor()).norm(), 1e-3);
  int fell_back = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const float* z = w.colliding.row(i).data();
    const ResolveResult b = without.solve(z);
    const ResolveResult a = with.solve(z, nullptr, given.data());
    const ResolveResult plain = with.solve(z);
    EXPECT_TRUE(a.certified) << i;
    EXPECT_EQ(test::brute_force_pairs(a.mesh_after, w.space->faces()), 0) << i;
    EXPECT_FALSE(plain.given_anchor) << i;
    if (!a.fallback) {
      EXPECT_FALSE(a.given_anchor) << i;  // no fallback ran: the anchor was not even checked
      EXPECT_EQ(a.Z, plain.Z) << i;
      EXPECT_EQ(a.exact_checks, plain.exact_checks) << i;
      continue;
    }
    ++fell_back;
    EXPECT_TRUE(a.given_anchor) << i;
    EXPECT_EQ(a.exact_checks, b.exact_checks + 1 + o.fallback_steps) << i;
    // Z = Z_R + t (given - Z_R), t in (0, 1], a multiple of 2^-steps.
    {
      SCOPED_TRACE(i);
      expect_bisected_towards(a.Z, b.Z, given, o.fallback_steps);
    }
    // A colliding anchor is passed over: the Resolver's anchor's answer, one check more.
    const ResolveResult c = with.solve(z, nullptr, w.colliding.row((i + 1) % w.colliding.rows()).data());
    EXPECT_FALSE(c.given_anchor) << i;
    EXPECT_EQ(c.Z, plain.Z) << i;
    EXPECT_EQ(c.exact_checks, plain.exact_checks + 1) << i;
  }
  EXPECT_GE(fell_back, 1);
  Eigen::VectorXf nan = given;
  nan[1] = std::nanf("");
  EXPECT_THROW(with.solve(w.colliding.row(0).data(), nullptr, nan.data()), InvalidArgument);
}

// The response's exact queries: the faces of the colliding pairs (with and without depths)
// and the yes / no answer agree with the brute-force reference on colliding and free meshes.
TEST(Resolve, ExactQueriesAgreeWithBruteForce) {
  const World& w = world();
  const Resolver resolver(*w.space, *w.net, *w.exact);
  std::vector<Vertices> meshes{decode(resolver.anchor())};
  for (int i = 0; i < w.colliding.rows(); ++i) meshes.push_back(decode(w.colliding.row(i).transpose()));
  int colliding = 0;
  for (const Vertices& V : meshes) {
    const std::vector<int> faces = test::brute_force_faces(V, w.space->faces());
    const ExactCheck e = exact_check(*w.exact, V);
    EXPECT_EQ(e.faces, faces);
    EXPECT_EQ(exact_colliding_faces(*w.exact, V), faces);
    EXPECT_EQ(exact_collides(*w.exact, V), !faces.empty());
    EXPECT_EQ(e.pairs, test::brute_force_pairs(V, w.space->faces()));
    colliding += !faces.empty();
  }
  EXPECT_EQ(colliding, int(w.colliding.rows()));  // the anchor is free, every start collides
}

// The local fallback moves the latent blocks of the colliding domains only, most involved
// first (involvement from the attention and an independent brute-force list of the colliding
// faces), and bisects towards the first exactly free point: the blocks it does not move keep
// Z_R's values, the ones it moves lie on their segment to the anchor's at one common t.
TEST(Resolve, LocalFallbackMovesOnlyTheCollidingDomains) {
  const World& w = world();
  const int z0 = w.space->embedding().z0(), z2 = w.space->embedding().z2();
  ASSERT_EQ(z0 + z0 * z2, w.space->latent_dim());
  const MatrixXfR M = w.space->embedding().attention();
  const Faces& F = w.space->faces();
  auto block = [&](int k) {
    std::vector<int> idx{k};
    for (int j = 0; j < z2; ++j) idx.push_back(z0 + k * z2 + j);
    return idx;
  };
  ResolveOptions o;
  o.max_iterations = 1;
  o.max_rounds = 1;
  o.exact_refine = false;
  o.push_fallback = false;  // the push fallback has its own test
  ResolveOptions whole = o, none = o;
  whole.local_fallback = false;
  none.exact_fallback = false;
  const Resolver local(*w.space, *w.net, *w.exact, o), seg(*w.space, *w.net, *w.exact, whole),
      rounds(*w.space, *w.net, *w.exact, none);
  ASSERT_TRUE(local.has_anchor());
  const Eigen::VectorXf& za = local.anchor();
  int fell_back = 0, partial = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const ResolveResult a = local.solve(w.colliding.row(i).data());
    const ResolveResult b = seg.solve(w.colliding.row(i).data());
    const ResolveResult r = rounds.solve(w.colliding.row(i).data());  // Z_R
    ASSERT_TRUE(a.certified) << i;
    EXPECT_EQ(test::brute_force_pairs(decode(a.Z), F), 0) << i;
    EXPECT_EQ(a.fallback, b.fallback) << i;
    if (!a.fallback) {
      EXPECT_EQ(a.Z, b.Z) << i;
      EXPECT_EQ(a.fallback_domains, 0) << i;
      continue;
    }
    ++fell_back;
    ASSERT_GE(a.fallback_domains, 1) << i;
    ASSERT_LE(a.fallback_domains, z0) << i;
    // Checks: one per domain tried (the last, all domains, is the anchor: no check), then the
    // bisection.
    EXPECT_EQ(a.exact_checks, r.exact_checks + std::min(a.fallback_domains, z0 - 1) + o.fallback_steps) << i;
    // The domains that did not move keep Z_R's coordinates exactly; the moved ones share t.
    int moved = 0;
    double t = -1;
    for (int k = 0; k < z0; ++k) {
      const std::vector<int> idx = block(k);
      bool same = true;
      for (const int j : idx) same = same && a.Z[j] == r.Z[j];
      if (same) continue;
      ++moved;
      for (const int j : idx) {
        const double d = double(za[j]) - double(r.Z[j]);
        if (std::abs(d) < 1e-6) continue;
        const double tj = (double(a.Z[j]) - double(r.Z[j])) / d;
        if (t < 0) t = tj;
        EXPECT_NEAR(tj, t, 1e-4) << i << " domain " << k;
      }
    }
    EXPECT_LE(moved, a.fallback_domains) << i;
    EXPECT_GT(t, 0) << i;
    EXPECT_LE(t, 1 + 1e-6) << i;
    if (a.fallback_domains == 1) {
      ++partial;
      // The one moved domain is the most involved in Z_R's collisions.
      const std::vector<int> faces = test::brute_force_faces(r.mesh_after, F);
      ASSERT_FALSE(faces.empty()) << i;
      Eigen::VectorXd inv = Eigen::VectorXd::Zero(z0);
      for (const int f : faces)
        for (int k = 0; k < z0; ++k)
          inv[k] += (double(M(k, F(f, 0))) + M(k, F(f, 1)) + M(k, F(f, 2))) / 3;
      int best = 0;
      inv.maxCoeff(&best);
      for (const int j : block(best)) EXPECT_NE(a.Z[j], r.Z[j]) << i;
      for (int k = 0; k < z0; ++k) {
        if (k == best) continue;
        for (const int j : block(k)) EXPECT_EQ(a.Z[j], r.Z[j]) << i;
      }
    }
  }
  EXPECT_GE(fell_back, 1);
  std::printf("local fallback: %d of %d starts fell back, %d moved one domain\n", fell_back,
              int(w.colliding.rows()), partial);
}

// The push fallback's displacement field: on one pair of crossing triangles it moves each
// by half the penetration depth along the axis, so the full field separates them (exactly,
// to touching: 1 + 1e-6 of it is free) and half of it does not; on the tube's starts its
// energy is the exact PDe-sum and it moves only the corners of the colliding faces
// (independent brute-force list).
TEST(Resolve, PushFieldSeparatesAlongThePenetrationAxes) {
  Vertices V(6, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0.2, 0.2, -1, 0.2, 0.2, 1, 1, 1, 0;
  Faces F(2, 3);
  F << 0, 1, 2, 3, 4, 5;
  const auto det = make_exact_detector(F, V);
  const PushField p = exact_push_field(*det, V);
  ASSERT_TRUE(p.colliding);
  EXPECT_NEAR(p.energy, 0.18, 1e-12);  // depth 0.3 sqrt(2)
  EXPECT_NEAR(p.energy, exact_check(*det, V).energy, 1e-15);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(p.D.row(i), p.D.row(0));          // a rigid move of each triangle
    EXPECT_EQ(p.D.row(3 + i), -p.D.row(0));     // and the opposite one of the other
  }
  EXPECT_NEAR(p.D.row(0).norm(), 0.15 * std::sqrt(2.0), 1e-12);
  EXPECT_EQ(test::brute_force_pairs(Vertices(V + (1 + 1e-6) * p.D), F), 0);
  EXPECT_EQ(test::brute_force_pairs(Vertices(V + 0.5 * p.D), F), 1);
  EXPECT_FALSE(exact_push_field(*det, Vertices(V + 2 * p.D)).colliding);

  const World& w = world();
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const Vertices Vi = decode(w.colliding.row(i).transpose());
    const PushField q = exact_push_field(*w.exact, Vi);
    const ExactCheck e = exact_check(*w.exact, Vi);
    EXPECT_TRUE(q.colliding) << i;
    EXPECT_NEAR(q.energy, e.energy, 1e-9 * e.energy) << i;
    std::vector<char> corner(size_t(Vi.rows()), 0);
    for (const int f : test::brute_force_faces(Vi, w.space->faces()))
      for (int k = 0; k < 3; ++k) corner[size_t(w.space->faces()(f, k))] = 1;
    for (Eigen::Index v = 0; v < Vi.rows(); ++v)
      if (!corner[size_t(v)]) {
        EXPECT_EQ(q.D.row(v).norm(), 0) << i << " vertex " << v;
      }
  }
}

// The push fallback runs beside the anchor's and its answer is kept only when its mesh moved
// less: against the same resolver without it, every answer is certified (brute force), never
// moves the mesh more, is the anchor's answer bit for bit when not pushed, and lies in the
// box when pushed.
TEST(Resolve, PushFallbackKeepsTheNearerCertifiedAnswer) {
  const World& w = world();
  ResolveOptions o;
  o.max_iterations = 1;  // rounds that cannot succeed: every start falls back
  o.max_rounds = 1;
  ResolveOptions off = o;
  off.push_fallback = false;
  const Resolver with(*w.space, *w.net, *w.exact, o), without(*w.space, *w.net, *w.exact, off);
  auto moved = [](const ResolveResult& r) {
    return (r.mesh_after - r.mesh_before).rowwise().norm().mean();
  };
  int pushed = 0;
  double sum_with = 0, sum_without = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const ResolveResult a = with.solve(w.colliding.row(i).data());
    const ResolveResult b = without.solve(w.colliding.row(i).data());
    ASSERT_TRUE(a.certified && b.certified) << i;
    EXPECT_TRUE(a.fallback) << i;
    EXPECT_FALSE(b.pushed) << i;
    EXPECT_EQ(test::brute_force_pairs(decode(a.Z), w.space->faces()), 0) << i;
    EXPECT_EQ(a.iterations, b.iterations) << i;
    EXPECT_GT(a.exact_checks, b.exact_checks) << i;  // the push's checks are counted
    EXPECT_EQ(a.fallback_domains, b.fallback_domains) << i;
    EXPECT_LE(moved(a), moved(b)) << i;
    sum_with += moved(a);
    sum_without += moved(b);
    if (!a.pushed) {
      EXPECT_EQ(a.Z, b.Z) << i;
      continue;
    }
    ++pushed;
    EXPECT_LT(moved(a), moved(b)) << i;
    for (int j = 0; j < w.space->latent_dim(); ++j) {
      const float z = w.colliding(i, j);
      EXPECT_GE(a.Z[j], std::min(w.space->box().lo[j], z)) << i;
      EXPECT_LE(a.Z[j], std::max(w.space->box().hi[j], z)) << i;
    }
  }
  std::printf("push fallback: %d of %d answers pushed, mean displacement %.4f (anchor only %.4f)\n",
              pushed, int(w.colliding.rows()), sum_with / w.colliding.rows(),
              sum_without / w.colliding.rows());
  EXPECT_GE(pushed, 1);
  ResolveOptions bad;
  bad.push_iterations = 0;
  EXPECT_THROW(Resolver(*w.space, *w.net, *w.exact, bad), InvalidArgument);
}

// ResolveMetric::Mesh: the rounds minimise (Z - Z*)^T G (Z - Z*) with G = L J^T J / tr + I,
// J the Jacobian of decode at Z* (here by central differences, independently of the
// resolver's forward ones). Each metric's solution is (nearly) the better one in its own
// metric, and the mesh metric's moves the decoded mesh less on average.
TEST(Resolve, MeshMetricMovesTheMeshLess) {
  const World& w = world();
  const int L = w.space->latent_dim();
  ResolveOptions o;
  o.max_rounds = 1;
  o.exact_fallback = false;
  o.exact_refine = false;
  ResolveOptions m = o;
  m.metric = ResolveMetric::Mesh;
  const Resolver lat(*w.space, *w.net, *w.exact, o), mesh(*w.space, *w.net, *w.exact, m);
  int both = 0, own_lat = 0, own_mesh = 0;
  double drift_lat = 0, drift_mesh = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const Eigen::VectorXf zs = w.colliding.row(i).transpose();
    const ResolveResult a = lat.solve(zs.data()), b = mesh.solve(zs.data());
    // The box (widened to hold Z*) holds in the whitened variables too.
    for (int k = 0; k < L; ++k) {
      EXPECT_GE(b.Z[k], std::min(w.space->box().lo[k], zs[k]) - 1e-6f) << i;
      EXPECT_LE(b.Z[k], std::max(w.space->box().hi[k], zs[k]) + 1e-6f) << i;
    }
    EXPECT_EQ(b.constraint, w.net->probability(b.Z.data())) << i;
    if (!a.solver_success || !b.solver_success) continue;
    ++both;
    const Vertices V0 = decode(zs);
    Eigen::MatrixXd J(V0.size(), L);
    for (int j = 0; j < L; ++j) {
      const double h = 1e-3 * double(w.space->box().hi[j] - w.space->box().lo[j]);
      Eigen::VectorXf p = zs, q = zs;
      p[j] += float(h);
      q[j] -= float(h);
      const Vertices Vp = decode(p), Vq = decode(q);
      J.col(j) = (Eigen::Map<const Eigen::VectorXd>(Vp.data(), Vp.size()) -
                  Eigen::Map<const Eigen::VectorXd>(Vq.data(), Vq.size())) /
                 (double(p[j]) - double(q[j]));
    }
    Eigen::MatrixXd G = J.transpose() * J;
    G *= L / G.trace();
    G.diagonal().array() += 1;
    const Eigen::VectorXd da = (a.Z - zs).cast<double>(), db = (b.Z - zs).cast<double>();
    own_lat += da.squaredNorm() <= db.squaredNorm() * (1 + 1e-3);
    own_mesh += db.dot(G * db) <= da.dot(G * da) * (1 + 1e-3);
    drift_lat += (a.mesh_after - V0).rowwise().norm().mean();
    drift_mesh += (b.mesh_after - V0).rowwise().norm().mean();
  }
  std::printf("mesh metric: %d starts solved by both; own metric better %d (latent) / %d (mesh); "
              "mean drift %.4g (latent) / %.4g (mesh)\n", both, own_lat, own_mesh,
              drift_lat / std::max(both, 1), drift_mesh / std::max(both, 1));
  ASSERT_GE(both, 4);
  EXPECT_GE(own_lat, both - 1);
  EXPECT_GE(own_mesh, both - 1);
  EXPECT_LT(drift_mesh, drift_lat);
  EXPECT_EQ(to_string(ResolveMetric::Mesh), "mesh");
  EXPECT_EQ(parse_resolve_metric("latent"), ResolveMetric::Latent);
  EXPECT_EQ(parse_resolve_metric("mesh"), ResolveMetric::Mesh);
  EXPECT_THROW(parse_resolve_metric("euclid"), InvalidArgument);
}

TEST(Resolve, ExactRefinementPullsBackToTheTrueBoundary) {
  const World& w = world();
  ResolveOptions on;
  on.push_fallback = false;  // one fallback, so that refined and unrefined answers pair up
  ResolveOptions off = on;
  off.exact_refine = false;
  const Resolver with(*w.space, *w.net, *w.exact, on), without(*w.space, *w.net, *w.exact, off);
  const int steps = with.options().refine_steps;
  int nearer = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const Eigen::VectorXf zs = w.colliding.row(i).transpose();
    const ResolveResult a = with.solve(zs.data());
    const ResolveResult b = without.solve(zs.data());
    ASSERT_TRUE(a.certified && b.certified) << i;
    EXPECT_EQ(b.refine_t, 1);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.classifier_success, b.classifier_success);
    EXPECT_EQ(a.exact_checks, b.exact_checks + steps);
    EXPECT_EQ(test::brute_force_pairs(decode(a.Z), w.space->faces()), 0) << i;
    EXPECT_LE(a.distance, b.distance + 1e-6) << i;
    // Z = Z* + t (Z_unrefined - Z*), t in (0, 1] a multiple of 2^-steps, and the point one
    // step nearer Z* collides: the result is on the exact boundary to 2^-steps of the segment.
    const double t = a.refine_t;
    EXPECT_GT(t, 0);
    EXPECT_LE(t, 1);
    EXPECT_NEAR(t * (1 << steps), std::round(t * (1 << steps)), 1e-9);
    const Eigen::VectorXf d = b.Z - zs;
    // (t = 1: nothing nearer was free, Z is the unrefined point itself.)
    EXPECT_EQ(a.Z, t == 1 ? b.Z : Eigen::VectorXf(zs + float(t) * d)) << i;
    const Eigen::VectorXf before = zs + float(t - std::ldexp(1.0, -steps)) * d;
    EXPECT_GT(test::brute_force_pairs(decode(before), w.space->faces()), 0) << i;
    nearer += t < 1;
  }
  EXPECT_GE(nearer, 1);
}

// The batched gradient and ray search (active learning's boundary strategy) agree row by
// row with the one-code versions, on colliding starts and on free ones (distance 0, the start
// itself), and every end point is on the feasible side.
TEST(Resolve, BatchedRaysMatchTheOneCodeRays) {
  const World& w = world();
  const int L = w.space->latent_dim();
  MatrixXfR Z(w.colliding.rows() + 3, L);
  Z.topRows(w.colliding.rows()) = w.colliding;
  Z.bottomRows(3) = MatrixXfR::Zero(3, L);  // the mean code: free
  for (int j = 0; j < L; ++j) Z(Z.rows() - 1, j) = w.colliding(0, j) * 0.5f;  // halfway in
  MatrixXfR G;
  const Eigen::VectorXf logits = w.net->logits_and_gradients(Z, G);
  ASSERT_EQ(G.rows(), Z.rows());
  ASSERT_EQ(G.cols(), L);
  for (int i = 0; i < Z.rows(); ++i) {
    Eigen::VectorXf g(L);
    const double l = w.net->logit_and_gradient(Z.row(i).data(), g.data());
    EXPECT_NEAR(logits[i], l, 1e-4 * (1 + std::abs(l))) << i;
    EXPECT_LT((G.row(i).transpose() - g).norm(), 1e-4 * (1 + g.norm())) << i;
  }
  MatrixXfR ends;
  const Eigen::VectorXd d = gradient_ray_distances(*w.net, Z, 0.5, 1e4, &ends);
  int found = 0;
  for (int i = 0; i < Z.rows(); ++i) {
    Eigen::VectorXf zb;
    const double one = gradient_ray_distance(*w.net, Z.row(i).data(), 0.5, 1e4, &zb);
    ASSERT_EQ(std::isfinite(one), std::isfinite(d[i])) << i;
    if (!std::isfinite(one)) continue;
    ++found;
    EXPECT_NEAR(d[i], one, 1e-3 * (1 + one)) << i;
    EXPECT_LT((ends.row(i).transpose() - zb).norm(), 1e-3 * (1 + one)) << i;
    EXPECT_LE(w.net->probability(ends.row(i).data()), 0.5) << i;
    EXPECT_NEAR((ends.row(i) - Z.row(i)).norm(), d[i], 1e-4 * (1 + d[i])) << i;
    if (w.net->probability(Z.row(i).data()) <= 0.5) {
      EXPECT_EQ(d[i], 0) << i;
    }
  }
  EXPECT_GE(found, int(w.colliding.rows()) / 2);
  EXPECT_EQ(gradient_ray_distances(*w.net, MatrixXfR(0, L), 0.5, 1e4).size(), 0);
  EXPECT_THROW(gradient_ray_distances(*w.net, MatrixXfR::Zero(2, L + 1), 0.5, 1e4), InvalidArgument);
}

TEST(Resolve, NoFartherThanSimpleBaselines) {
  const World& w = world();
  ResolveOptions o;
  o.max_rounds = 1;  // compare one solve at the 0.5 bound
  o.max_iterations = 1000;
  o.keep_in_box = false;  // the baselines are unbounded too
  o.exact_fallback = false;  // compare the solver alone
  o.exact_refine = false;
  int rays = 0, paths = 0;
  double ray_ratio = 0, path_ratio = 0, auglag_ratio = 0;
  int auglag_ok = 0;
  for (int i = 0; i < w.colliding.rows(); ++i) {
    const float* zs = w.colliding.row(i).data();
    const ResolveResult r = run(i, o);
    ASSERT_TRUE(r.solver_success) << "start " << i;
    EXPECT_LE(r.constraint, 0.5);
    // The solver's bound sits 1e-3 logit inside 0.5: allow that much.
    Eigen::VectorXf zb;
    const double ray = gradient_ray_distance(*w.net, zs, 0.5, 1e4, &zb);
    if (std::isfinite(ray)) {
      EXPECT_LE(w.net->probability(zb.data()), 0.5);
      EXPECT_LE(r.distance, ray * 1.01 + 1e-4) << "start " << i;
      ray_ratio += r.distance / ray;
      ++rays;
    }
    const double path = descent_path_distance(*w.net, zs, 0.5, 0.02, 20000, &zb);
    ASSERT_TRUE(std::isfinite(path)) << "start " << i;
    EXPECT_LE(w.net->probability(zb.data()), 0.5);
    // SLSQP is a local method on a non-convex set: it may end at another local minimum
    // than the descent path does; it must be comparable on each start and on average.
    EXPECT_LE(r.distance, path * 1.25 + 1e-4) << "start " << i;
    path_ratio += r.distance / path;
    ++paths;
    ResolveOptions a = o;
    a.max_iterations = 300;
    a.algorithm = ResolveAlgorithm::AuglagLbfgs;
    const ResolveResult ra = run(i, a);
    if (ra.solver_success) {
      ++auglag_ok;
      auglag_ratio += ra.distance / path;
    }
  }
  std::printf("slsqp distance / gradient ray %.3f (%d starts with a ray), / descent path %.3f "
              "(%d); auglag solved %d, distance / descent path %.3f\n",
              ray_ratio / std::max(rays, 1), rays, path_ratio / paths, paths, auglag_ok,
              auglag_ratio / std::max(auglag_ok, 1));
  EXPECT_LE(path_ratio / paths, 1.05);
  EXPECT_GE(auglag_ok, 1);
}

// A start whose decoded mesh is already exactly collision-free is its own answer: not moved
// (the refinement used to stop 2^-refine_steps of the way to a point the rounds found, and
// --no-refine moved it all the way), certified, no round run.
TEST(Resolve, FreeStartIsReturnedUnmoved) {
  const World& w = world();
  const MatrixXfR Z = w.space->box().sample(99, 0, 200);
  int tried = 0;
  for (Eigen::Index i = 0; i < Z.rows() && tried < 3; ++i) {
    const Vertices V = decode(Z.row(i).transpose());
    if (exact_check(*w.exact, V).colliding) continue;
    ++tried;
    for (bool refine : {true, false}) {
      ResolveOptions o;
      o.exact_refine = refine;
      const ResolveResult r = resolve(*w.space, *w.net, *w.exact, Z.row(i).data(), o);
      EXPECT_TRUE(r.certified);
      EXPECT_EQ(r.solver_status, "free_start");
      EXPECT_EQ(r.rounds, 0);
      EXPECT_EQ(r.iterations, 0);
      EXPECT_EQ(r.Z, Eigen::VectorXf(Z.row(i).transpose()));
      EXPECT_EQ(r.mesh_after, V);
      EXPECT_EQ(r.mesh_before, V);
      EXPECT_EQ(r.distance, 0.0);
      EXPECT_EQ(r.pairs_before, 0);
      EXPECT_FLOAT_EQ(float(r.constraint), w.net->probability(Z.row(i).data()));
      EXPECT_EQ(r.classifier_success, r.constraint <= o.threshold);
    }
  }
  EXPECT_EQ(tried, 3);
}

// Resolver::solve with a residual: a zero residual gives the plain response's point; a
// ripple rides along every exact check, so what is certified (and reported) is
// decode(Z) + R, free by the brute force, with decode(Z*) + R as the start.
TEST(Resolve, ResidualRidesAlongEveryExactCheck) {
  const World& w = world();
  const Resolver resolver(*w.space, *w.net, *w.exact);
  const Eigen::Index nv = w.space->reference().rows();
  Vertices ripple(nv, 3);
  for (Eigen::Index v = 0; v < nv; ++v)
    ripple.row(v) = 0.01 * Eigen::RowVector3d(std::sin(7.0 * v), std::cos(5.0 * v), std::sin(3.0 * v + 1));
  int certified = 0;
  for (Eigen::Index i = 0; i < std::min<Eigen::Index>(3, w.colliding.rows()); ++i) {
    const float* z = w.colliding.row(i).data();
    const ResolveResult plain = resolver.solve(z);
    const Vertices zero = Vertices::Zero(nv, 3);
    const ResolveResult same = resolver.solve(z, &zero);
    EXPECT_EQ(same.Z, plain.Z);
    EXPECT_EQ(same.mesh_after, plain.mesh_after);
    EXPECT_EQ(same.certified, plain.certified);
    const ResolveResult r = resolver.solve(z, &ripple);
    EXPECT_EQ(r.mesh_before, Vertices(decode(w.colliding.row(i).transpose()) + ripple));
    EXPECT_EQ(r.mesh_after, Vertices(decode(r.Z) + ripple));
    if (r.certified) {
      ++certified;
      EXPECT_EQ(test::brute_force_pairs(r.mesh_after, w.space->faces()), 0);
    }
  }
  EXPECT_GE(certified, 1);
  const Vertices bad = Vertices::Zero(nv - 1, 3);
  EXPECT_THROW(resolver.solve(w.colliding.row(0).data(), &bad), InvalidArgument);
}

TEST(Resolve, Deterministic) {
  for (int i = 0; i < 2; ++i) {
    const ResolveResult a = run(i), b = run(i);
    EXPECT_EQ(a.Z, b.Z);
    EXPECT_EQ(a.iterations, b.iterations);
    EXPECT_EQ(a.rounds, b.rounds);
    EXPECT_EQ(a.certified, b.certified);
  }
}

TEST(Resolve, TypedErrors) {
  const World& w = world();
  const float* z = w.colliding.row(0).data();
  // A detector for another latent size.
  LabelledSamples s;
  s.zall = MatrixXfR::Random(40, 6);
  s.domain_energy = MatrixXfR::Zero(40, 2);
  s.energy = Eigen::VectorXd::Zero(40);
  s.pairs = Eigen::VectorXi::Zero(40);
  s.colliding = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Zero(40);
  for (int i = 0; i < 20; ++i) {
    s.energy[i] = 1e-3;
    s.domain_energy(i, 0) = 1e-3f;
    s.pairs[i] = 1;
    s.colliding[i] = 1;
  }
  DetectorNetOptions d;
  d.cse_hidden = {8, 8, 8};
  d.cp_hidden = {8, 8, 8, 8};
  d.classifier_hidden = {4, 4};
  d.epochs = 1;
  const CollisionDetectorNet other = CollisionDetectorNet::train(s, 2, d);
  EXPECT_THROW(resolve(*w.space, other, *w.exact, z), TopologyError);
  const std::string dir = temp("errors");
  other.save(dir + "/other.pt");
  EXPECT_THROW(CollisionDetectorNet::load(dir + "/other.pt", w.space->latent_dim()), TopologyError);
  // An exact detector for another mesh.
  Vertices V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Faces F(1, 3);
  F << 0, 1, 2;
  const auto tri = make_exact_detector(F, V);
  EXPECT_THROW(resolve(*w.space, *w.net, *tri, z), TopologyError);
  // Bad options and codes.
  ResolveOptions o;
  o.threshold = 1.5;
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, z, o), InvalidArgument);
  o = {};
  o.min_threshold = 0.6;
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, z, o), InvalidArgument);
  o = {};
  o.max_rounds = 0;
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, z, o), InvalidArgument);
  o = {};
  o.fallback_steps = 0;
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, z, o), InvalidArgument);
  o = {};
  o.refine_steps = 61;
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, z, o), InvalidArgument);
  Eigen::VectorXf bad = w.colliding.row(0).transpose();
  bad[1] = std::nanf("");
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, bad.data()), InvalidArgument);
  EXPECT_THROW(resolve(*w.space, *w.net, *w.exact, nullptr), InvalidArgument);
  EXPECT_THROW(parse_resolve_algorithm("newton"), InvalidArgument);
}

TEST(Cli, ResolveRandomWritesMeshesAndSummaries) {
  const World& w = world();
  const std::string out = temp("cli_random");
  const CmdResult r = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                          " --random 3 --seed 12 --out " + out + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const nlohmann::json sum = nlohmann::json::parse(r.out);
  EXPECT_EQ(sum, read_json(out + "/summary.json"));
  EXPECT_EQ(sum["poses"], 3);
  for (const char* k : {"solver_success_rate", "certified_rate", "energy_decrease", "drift_mm",
                        "median_iterations", "median_ms"})
    EXPECT_TRUE(sum.contains(k)) << k;
  const nlohmann::json poses = read_json(out + "/poses.json");
  ASSERT_EQ(poses.size(), 3u);
  double certified = 0;
  for (const auto& p : poses) {
    const std::string id = p["id"];
    for (const char* k : {"certified", "solver_success", "iterations", "ms", "energy_before",
                          "energy_after", "drift_mm", "rounds"})
      EXPECT_TRUE(p.contains(k)) << k;
    EXPECT_GT(p["energy_before"].get<double>(), 0);
    const TriMesh in = read_obj(out + "/" + id + "_in.obj");
    const TriMesh o = read_obj(out + "/" + id + "_out.obj");
    EXPECT_EQ(in.F, w.space->faces());
    EXPECT_GT(test::brute_force_pairs(in.V, in.F), 0);
    EXPECT_EQ(p["certified"].get<bool>(), test::brute_force_pairs(o.V, o.F) == 0);
    EXPECT_NEAR(p["drift_mm"].get<double>(), 1000 * (in.V - o.V).rowwise().norm().mean(),
                1e-6 * (1 + p["drift_mm"].get<double>()));
    certified += p["certified"].get<bool>();
  }
  EXPECT_DOUBLE_EQ(sum["certified_rate"].get<double>(), certified / 3);
  // The ids are the box indices of seed 12: the same first codes the world kept.
  const std::string first = poses[0]["id"];
  const MatrixXfR Z = w.space->box().sample(12, std::stoll(first), 1);
  EXPECT_EQ(Z, w.colliding.topRows(1));
  EXPECT_EQ(sum["local_fallback"], true);
  EXPECT_EQ(sum["push_fallback"], true);
  double pushed = 0;
  for (const auto& p : poses) {
    EXPECT_EQ(p["fallback_domains"].get<int>() > 0, p["fallback"].get<bool>()) << p["id"];
    if (p["pushed"].get<bool>()) {
      EXPECT_TRUE(p["fallback"].get<bool>()) << p["id"];
    }
    pushed += p["pushed"].get<bool>();
  }
  EXPECT_DOUBLE_EQ(sum["pushed_rate"].get<double>(), pushed / 3);
  // Rerun into the same folder with one start: the earlier run's meshes go (the folder never
  // mixes two runs beside one poses.json); a file of the user's stays.
  { std::ofstream(out + "/notes.txt") << "mine\n"; }
  const CmdResult r1 = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                           " --random 1 --seed 12 --out " + out + " --json");
  ASSERT_EQ(r1.status, 0) << r1.out;
  int objs = 0;
  for (const auto& e : fs::directory_iterator(out)) objs += e.path().extension() == ".obj";
  EXPECT_EQ(objs, 2);
  EXPECT_EQ(read_json(out + "/poses.json").size(), 1u);
  EXPECT_TRUE(fs::exists(out + "/notes.txt"));
  auto count_objs = [](const std::string& dir) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir)) n += e.path().extension() == ".obj";
    return n;
  };
  const std::string id = read_json(out + "/poses.json")[0]["id"];
  // A run's own output as the next run's --input, in the same folder: the input is read, and
  // not removed with the earlier run's meshes.
  const std::string earlier_out = out + "/" + id + "_out.obj";
  const CmdResult r3 = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path + " --input " +
                           earlier_out + " --out " + out);
  ASSERT_EQ(r3.status, 0) << r3.out;
  EXPECT_TRUE(fs::exists(earlier_out));
  EXPECT_TRUE(fs::exists(out + "/" + id + "_out_out.obj"));
  EXPECT_EQ(count_objs(out), 3);
  // A run killed before its poses.json (simulated: its pending index and meshes, no
  // poses.json): the next run removes those meshes too.
  fs::remove(out + "/poses.json");
  fs::remove(out + "/summary.json");
  { std::ofstream(out + "/poses.pending.json") << "[\"" + id + "_out\", \"77\"]"; }
  { std::ofstream(out + "/77_in.obj") << "v 0 0 0\n"; }
  const CmdResult r4 = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                           " --random 1 --seed 12 --out " + out + " --json");
  ASSERT_EQ(r4.status, 0) << r4.out;
  EXPECT_FALSE(fs::exists(out + "/77_in.obj"));
  EXPECT_FALSE(fs::exists(out + "/" + id + "_out_out.obj"));
  EXPECT_FALSE(fs::exists(out + "/poses.pending.json"));
  EXPECT_EQ(count_objs(out), 2);  // this run's pair (the --input file above was this id's _out)
  // Several detectors over that single-detector folder, then one again: each run removes the
  // other layout's files; a detector file whose stem is no folder name ("...pt": "..") is
  // named "detector", never a path outside --out.
  const std::string alpha = temp("cli_random_alpha") + "/alpha.pt";
  fs::copy_file(w.detector_path, alpha);
  fs::copy_file(w.detector_path, out + "/...pt");
  const CmdResult r5 = cli("resolve --model " + w.model_dir + " --detector " + alpha + " --detector " + out +
                           "/...pt --detector " + alpha + " --random 1 --seed 12 --out " + out + " --json");
  ASSERT_EQ(r5.status, 0) << r5.out;
  const nlohmann::json multi = read_json(out + "/summary.json");
  ASSERT_EQ(multi["detectors"].size(), 3u);
  EXPECT_EQ(multi["detectors"][0]["dir"], "alpha");
  EXPECT_EQ(multi["detectors"][1]["dir"], "detector");
  EXPECT_EQ(multi["detectors"][2]["dir"], "alpha_2");
  EXPECT_EQ(count_objs(out), 0);
  EXPECT_FALSE(fs::exists(out + "/poses.json"));
  for (const auto& d : multi["detectors"]) EXPECT_EQ(count_objs(out + "/" + d["dir"].get<std::string>()), 2);
  // A several-detector run killed before its summary (simulated: the summary it writes first,
  // one detector folder with its pending index): the next run removes those files too.
  const nlohmann::json done = read_json(out + "/summary.json");
  nlohmann::json killed = {{"pending", true}, {"detectors", nlohmann::json::array()}};
  for (const auto& d : done["detectors"]) killed["detectors"].push_back({{"dir", d["dir"]}});
  killed["detectors"].push_back({{"dir", "beta"}});
  std::ofstream(out + "/summary.json") << killed.dump();
  fs::create_directories(out + "/beta");
  std::ofstream(out + "/beta/poses.pending.json") << R"(["5"])";
  std::ofstream(out + "/beta/5_in.obj") << "v 0 0 0\n";
  const CmdResult r6 = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                           " --random 1 --seed 12 --out " + out + " --json");
  EXPECT_FALSE(fs::exists(out + "/beta"));
  ASSERT_EQ(r6.status, 0) << r6.out;
  for (const auto& d : multi["detectors"]) EXPECT_FALSE(fs::exists(out + "/" + d["dir"].get<std::string>()));
  EXPECT_EQ(done["detectors"].size(), 3u);
  EXPECT_EQ(count_objs(out), 2);
  EXPECT_TRUE(fs::exists(out + "/notes.txt"));
  // A folder another run is writing (its lock held here) is refused, left as it was.
  {
    const OutputLock held(out);
    const CmdResult busy = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                               " --random 1 --seed 12 --out " + out);
    EXPECT_NE(busy.status, 0);
    EXPECT_NE(busy.out.find("in use by another run"), std::string::npos) << busy.out;
    EXPECT_EQ(count_objs(out), 2);
  }
  // Option errors name the option, before any start is drawn.
  for (const std::string bad : {"--rounds 0", "--fallback-steps 0", "--refine-steps 61", "--threshold 1",
                                 "--min-threshold 0", "--max-iterations 0"}) {
    const CmdResult e = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                            " --random 1 --seed 12 --out " + out + "/bad " + bad);
    EXPECT_NE(e.status, 0) << bad;
    EXPECT_NE(e.out.find(bad.substr(0, bad.find(' '))), std::string::npos) << bad << ": " << e.out;
  }
  const CmdResult e = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                          " --random 1 --seed 12 --out " + out + "/bad --threshold 0.3 --min-threshold 0.4");
  EXPECT_NE(e.out.find("--min-threshold (0.4"), std::string::npos) << e.out;
  EXPECT_FALSE(fs::exists(out + "/bad"));
  // --no-local-fallback --no-push-fallback: a fallback moves every domain (the whole segment
  // to the anchor) and nothing is pushed.
  const std::string out2 = temp("cli_random_whole");
  const CmdResult r2 = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                           " --random 3 --seed 12 --out " + out2 +
                           " --json --no-local-fallback --no-push-fallback");
  ASSERT_EQ(r2.status, 0) << r2.out;
  EXPECT_EQ(nlohmann::json::parse(r2.out)["local_fallback"], false);
  EXPECT_EQ(nlohmann::json::parse(r2.out)["push_fallback"], false);
  EXPECT_EQ(nlohmann::json::parse(r2.out)["pushed_rate"], 0.0);
  for (const auto& p : read_json(out2 + "/poses.json")) {
    EXPECT_EQ(p["fallback_domains"].get<int>(),
              p["fallback"].get<bool>() ? w.space->embedding().z0() : 0) << p["id"];
    EXPECT_FALSE(p["pushed"].get<bool>()) << p["id"];
  }
}

TEST(Cli, ResolveLatentFileAndTwoDetectorsOnTheSameStarts) {
  const World& w = world();
  const std::string dir = temp("cli_latent");
  // Three codes, commas and spaces, a comment and a blank line.
  {
    std::ofstream f(dir + "/codes.txt");
    f << "# three colliding codes\n\n";
    for (int i = 0; i < 3; ++i) {
      for (int k = 0; k < w.colliding.cols(); ++k)
        f << (k ? (k % 2 ? ", " : " ") : "") << std::setprecision(9) << w.colliding(i, k);
      f << (i == 1 ? "  # a comment after a code\n" : "\n");
    }
  }
  CmdResult r = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                    " --latent " + dir + "/codes.txt --out " + dir + "/one --json");
  ASSERT_EQ(r.status, 0) << r.out;
  nlohmann::json sum = nlohmann::json::parse(r.out);
  EXPECT_EQ(sum["poses"], 3);
  const nlohmann::json poses = read_json(dir + "/one/poses.json");
  ASSERT_EQ(poses.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    // The start decodes the file's code exactly: the same mesh as the code itself.
    const TriMesh in = read_obj(dir + "/one/" + std::to_string(i) + "_in.obj");
    EXPECT_TRUE(in.V.isApprox(decode(w.colliding.row(i).transpose()), 1e-9)) << i;
    const ResolveResult rr = run(i);
    EXPECT_EQ(poses[i]["certified"].get<bool>(), rr.certified);
    EXPECT_EQ(poses[i]["iterations"].get<int>(), rr.iterations);
  }
  // --unit-mm: drift in millimetres for meshes in other units (the body: decimetres).
  r = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path + " --latent " + dir +
          "/codes.txt --unit-mm 100 --out " + dir + "/dm --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const nlohmann::json dm = read_json(dir + "/dm/poses.json");
  ASSERT_EQ(dm.size(), 3u);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(dm[i]["drift_mm"].get<double>(), 0.1 * poses[i]["drift_mm"].get<double>(),
                1e-9 * (1 + poses[i]["drift_mm"].get<double>()));
  expect_one_line_error("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                        " --latent " + dir + "/codes.txt --unit-mm 0 --out " + dir + "/dm0");
  // A code outside the latent box is resolved (and certified) with a warning naming how far
  // out it lies; poses.json and the summary record it. Inside the box: box_excess 0.
  for (int i = 0; i < 3; ++i) EXPECT_EQ(poses[i]["box_excess"], 0.0) << i;
  {
    const LatentBox& box = w.space->box();
    Eigen::VectorXf far = w.colliding.row(0).transpose();
    far[1] = box.hi[1] + 3.0f * (box.hi[1] - box.lo[1]);
    std::ofstream f(dir + "/far.txt");
    f << std::setprecision(9);
    for (const Eigen::VectorXf& z : {Eigen::VectorXf(w.colliding.row(1).transpose()), far}) {
      for (Eigen::Index k = 0; k < z.size(); ++k) f << (k ? " " : "") << z[k];
      f << "\n";
    }
  }
  r = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path + " --latent " + dir +
          "/far.txt --out " + dir + "/far");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("warning: 1 of 2 start codes lie outside the model's latent box (up to 3 box widths"),
            std::string::npos) << r.out;
  const nlohmann::json far_poses = read_json(dir + "/far/poses.json");
  ASSERT_EQ(far_poses.size(), 2u);
  EXPECT_EQ(far_poses[0]["box_excess"], 0.0);
  EXPECT_NEAR(far_poses[1]["box_excess"].get<double>(), 3.0, 1e-5);
  EXPECT_EQ(read_json(dir + "/far/summary.json")["starts_outside_box"], 1);
  // Two detectors (the same file twice, under two names): identical starts and results,
  // DIR/<stem>/ each and DIR/summary.json with both summaries.
  fs::copy_file(w.detector_path, dir + "/second.pt");
  r = cli("resolve --model " + w.model_dir + " --detector " + w.detector_path + " --detector " +
          dir + "/second.pt --random 2 --seed 12 --out " + dir + "/two --json");
  ASSERT_EQ(r.status, 0) << r.out;
  sum = nlohmann::json::parse(r.out);
  EXPECT_EQ(sum, read_json(dir + "/two/summary.json"));
  EXPECT_EQ(sum["poses"], 2);
  ASSERT_EQ(sum["detectors"].size(), 2u);
  const std::string a = sum["detectors"][0]["dir"], b = sum["detectors"][1]["dir"];
  EXPECT_EQ(b, "second");
  const nlohmann::json pa = read_json(dir + "/two/" + a + "/poses.json");
  const nlohmann::json pb = read_json(dir + "/two/" + b + "/poses.json");
  ASSERT_EQ(pa.size(), 2u);
  ASSERT_EQ(pb.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(pa[i]["id"], pb[i]["id"]);
    EXPECT_EQ(pa[i]["iterations"], pb[i]["iterations"]);
    EXPECT_EQ(pa[i]["distance"], pb[i]["distance"]);
  }
  EXPECT_EQ(sum["detectors"][0]["certified_rate"], sum["detectors"][1]["certified_rate"]);
  // Bad latent files: a NaN, a short row, a word, an empty file.
  const std::string base = "resolve --model " + w.model_dir + " --detector " + w.detector_path +
                           " --out " + dir + "/bad --latent ";
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name) << text;
    return dir + "/" + name;
  };
  std::string row;
  for (int k = 0; k < w.colliding.cols(); ++k) row += (k ? " " : "") + std::to_string(0.1 * k);
  std::string nan_row = row;
  nan_row.replace(0, 3, "nan");
  expect_one_line_error(base + write("nan.txt", row + "\n" + nan_row + "\n"));
  expect_one_line_error(base + write("short.txt", "1 2 3\n"));
  expect_one_line_error(base + write("long.txt", row + " 7\n"));
  expect_one_line_error(base + write("word.txt", "1 two 3\n"));
  expect_one_line_error(base + write("empty.txt", ""));
  const CmdResult e = cli(base + dir + "/nan.txt");
  EXPECT_NE(e.out.find("nan.txt:2"), std::string::npos) << e.out;  // file and line
  // A detector that records another model's fingerprint is refused by name.
  CollisionDetectorNet copy = CollisionDetectorNet::load(w.detector_path);
  EXPECT_EQ(copy.model_fingerprint(), "");
  copy.set_model_fingerprint("0123456789abcdef");
  copy.save(dir + "/foreign.pt");
  EXPECT_EQ(CollisionDetectorNet::load(dir + "/foreign.pt").model_fingerprint(), "0123456789abcdef");
  expect_one_line_error("resolve --model " + w.model_dir + " --detector " + dir +
                        "/foreign.pt --random 1 --out " + dir + "/bad");
  const CmdResult f = cli("resolve --model " + w.model_dir + " --detector " + dir +
                          "/foreign.pt --random 1 --out " + dir + "/bad");
  EXPECT_NE(f.out.find("another model"), std::string::npos) << f.out;
}

// bench-detect (the paper's Table 3) lives with the response tests for their model and detector.
TEST(Cli, BenchDetectScoresEveryDetectorOnTheSameSamples) {
  const World& w = world();
  const std::string dir = temp("cli_bench");
  fs::copy_file(w.detector_path, dir + "/copy.pt");
  const CmdResult r = cli("bench-detect --model " + w.model_dir + " --detector " + w.detector_path +
                          " --compare " + dir + "/copy.pt --samples 60 --fcl-samples 5 --seed 3 "
                          "--repeats 1 --defer-band 0.3 0.7 --json");
  ASSERT_EQ(r.status, 0) << r.out;
  const nlohmann::json js = nlohmann::json::parse(r.out);
  EXPECT_EQ(js["samples"], 60);
  EXPECT_EQ(js["fcl_samples"], 5);
  EXPECT_EQ(js["fcl_pair_disagreements"], 0);  // FCL both ways finds our pairs exactly
  EXPECT_EQ(js["flops_per_sample"].get<double>(), double(w.net->flops_per_sample()));
  // Without FCL timings the text table says so (it printed "nan ms nanx").
  const CmdResult t = cli("bench-detect --model " + w.model_dir + " --detector " + w.detector_path +
                          " --samples 20 --fcl-samples 0 --seed 3 --repeats 1");
  ASSERT_EQ(t.status, 0) << t.out;
  EXPECT_EQ(t.out.find("nan"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("not timed"), std::string::npos) << t.out;
  // The accuracy against labels recomputed here: the same box codes, brute-force pairs.
  const MatrixXfR Z = w.space->box().sample(3, 0, 60);
  int agree = 0, fn = 0, fp = 0, colliding = 0, deferred = 0, c_agree = 0;
  for (int i = 0; i < 60; ++i) {
    const bool truth = test::brute_force_pairs(decode(Z.row(i).transpose()), w.space->faces()) > 0;
    const float p = w.net->probability(Z.row(i).data());
    const bool said = p >= 0.5f;
    colliding += truth;
    agree += truth == said;
    fn += truth && !said;
    fp += !truth && said;
    // The cascade: [0.3, 0.7) to the exact detector (right by construction), the rest learned.
    const bool defer = p >= 0.3f && p < 0.7f;
    deferred += defer;
    c_agree += defer || (p >= 0.7f) == truth;
  }
  EXPECT_EQ(js["cascade"]["deferred"], deferred);
  EXPECT_NEAR(js["cascade"]["classify"].get<double>(), c_agree / 60.0, 1e-12);
  EXPECT_GE(js["cascade"]["classify"].get<double>(), js["accuracy"]["classify"].get<double>() - 1e-12);
  EXPECT_GT(js["cascade"]["us_per_sample"].get<double>(), 0);
  // Run end to end: its stages inside its wall time; the yes/no exact query timed beside.
  EXPECT_LE(js["cascade"]["network_s"].get<double>() + js["cascade"]["exact_s"].get<double>(),
            js["cascade"]["s"].get<double>() + 1e-9);
  EXPECT_GT(js["exact"]["ours_yes_no_ms_per_pose"].get<double>(), 0);
  EXPECT_GT(js["cascade"]["speedup_vs_yes_no_from_latent"].get<double>(), 0);
  expect_one_line_error("bench-detect --model " + w.model_dir + " --detector " + w.detector_path +
                        " --samples 10 --fcl-samples 0 --defer-band 0.7 0.3");
  {
    // --calibration FILE: the band evaluate chooses on every sample of FILE.
    CmdResult a = cli("augment --model " + w.model_dir + " --samples 40 --seed 8 --threads 1 --out " + dir +
                      "/cal.h5 --json");
    ASSERT_EQ(a.status, 0) << a.out;
    a = cli("evaluate --model " + w.model_dir + " --detector " + w.detector_path + " --data " + dir +
            "/cal.h5 --all --json");
    ASSERT_EQ(a.status, 0) << a.out;
    const nlohmann::json band = nlohmann::json::parse(a.out)["defer"];
    a = cli("bench-detect --model " + w.model_dir + " --detector " + w.detector_path +
            " --samples 30 --fcl-samples 0 --seed 3 --repeats 1 --calibration " + dir + "/cal.h5 --json");
    ASSERT_EQ(a.status, 0) << a.out;
    const nlohmann::json k = nlohmann::json::parse(a.out)["cascade"];
    EXPECT_EQ(k["lo"], band["lo"]);
    EXPECT_EQ(k["hi"], band["hi"]);
    EXPECT_EQ(k["calibration"]["samples"], 40);
    expect_one_line_error("bench-detect --model " + w.model_dir + " --detector " + w.detector_path +
                          " --samples 10 --fcl-samples 0 --defer-band 0.3 0.7 --calibration " + dir + "/cal.h5");
    // One sample: the rates of the absent class, the AUC and the misses' medians are not
    // numbers; the text says n/a (never nan), the JSON null.
    a = cli("augment --model " + w.model_dir + " --samples 1 --seed 8 --threads 1 --out " + dir +
            "/one.h5 --json");
    ASSERT_EQ(a.status, 0) << a.out;
    a = cli("evaluate --model " + w.model_dir + " --detector " + w.detector_path + " --data " + dir +
            "/one.h5 --all");
    ASSERT_EQ(a.status, 0) << a.out;
    EXPECT_EQ(a.out.find("nan"), std::string::npos) << a.out;
    EXPECT_NE(a.out.find("AUC n/a"), std::string::npos) << a.out;
    a = cli("evaluate --model " + w.model_dir + " --detector " + w.detector_path + " --data " + dir +
            "/one.h5 --all --json");
    ASSERT_EQ(a.status, 0) << a.out;
    EXPECT_TRUE(nlohmann::json::parse(a.out)["auc"].is_null()) << a.out;
  }
  EXPECT_NEAR(js["accuracy"]["collision_share"].get<double>(), colliding / 60.0, 1e-12);
  EXPECT_NEAR(js["accuracy"]["classify"].get<double>(), agree / 60.0, 1e-12);
  EXPECT_NEAR(js["accuracy"]["fn_rate"].get<double>(), fn / 60.0, 1e-12);
  EXPECT_NEAR(js["accuracy"]["fp_rate"].get<double>(), fp / 60.0, 1e-12);
  // The same network under another name: identical scores, no accuracy lost, equal FLOPs.
  ASSERT_EQ(js["compare"].size(), 1u);
  const nlohmann::json& o = js["compare"][0];
  EXPECT_EQ(o["classify"], js["accuracy"]["classify"]);
  EXPECT_EQ(o["fn_rate"], js["accuracy"]["fn_rate"]);
  EXPECT_EQ(o["classify_loss_points"].get<double>(), 0);
  EXPECT_EQ(o["flops_ratio"].get<double>(), 1);
  EXPECT_GT(o["speed_ratio"].get<double>(), 0);
  // A detector of another model is refused, as the main one or a compared one.
  CollisionDetectorNet foreign = CollisionDetectorNet::load(w.detector_path);
  foreign.set_model_fingerprint("00000000deadbeef");
  foreign.save(dir + "/foreign.pt");
  expect_one_line_error("bench-detect --model " + w.model_dir + " --detector " + dir +
                        "/foreign.pt --samples 10 --fcl-samples 0");
  expect_one_line_error("bench-detect --model " + w.model_dir + " --detector " + w.detector_path +
                        " --compare " + dir + "/foreign.pt --samples 10 --fcl-samples 0");
}

TEST(Cli, ResolveInputReportsTheEmbeddingError) {
  const World& w = world();
  const std::string out = temp("cli_input");
  // A colliding pose (a decoded colliding code) moved far from the reference's centroid: the
  // answer must come back where the input lay (it came back at the reference's centroid).
  const Eigen::RowVector3d shift(40.25, -17.5, 9.0);
  const Vertices input = (decode(w.colliding.row(0).transpose()).rowwise() + shift).eval();
  ASSERT_TRUE(exact_check(*w.exact, input).colliding);
  // `resolve --input OUT/NAME.obj --out OUT/RES --json`, stdout apart: a start code just
  // outside the latent box gets a warning on stderr.
  auto resolve_input = [&](const Vertices& V, const std::string& name, const std::string& res) {
    write_obj(out + "/" + name + ".obj", V, w.space->faces());
    return test::run_cli_bounded("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                                 " --input " + out + "/" + name + ".obj --out " + out + "/" + res + " --json");
  };
  const test::BoundedResult r = resolve_input(input, "pose", "res");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const nlohmann::json sum = nlohmann::json::parse(r.out);
  EXPECT_EQ(sum["poses"], 1);
  EXPECT_EQ(r.err.empty(), sum["starts_outside_box"] == 0) << r.err;
  ASSERT_TRUE(sum.contains("embedding_rms"));
  const double rms = sum["embedding_rms"];
  EXPECT_GE(rms, 0);
  EXPECT_LT(rms, 0.5);  // tube radius 1
  const TriMesh in = read_mesh(out + "/res/pose_in.obj"), res = read_mesh(out + "/res/pose_out.obj");
  const Eigen::RowVector3d c = input.colwise().mean();
  EXPECT_LT((in.V.colwise().mean() - c).norm(), 1e-6);
  EXPECT_LT((res.V.colwise().mean() - c).norm(), 1e-6);
  // The decoded start is the input up to the embedding's error, now without a translation.
  EXPECT_NEAR(std::sqrt((in.V - input).rowwise().squaredNorm().mean()), rms, 1e-6);
  const nlohmann::json poses = nlohmann::json::parse(std::ifstream(out + "/res/poses.json"));
  EXPECT_EQ(poses[0]["frame"], "input");
  EXPECT_GT(poses[0]["pairs_before"].get<int>(), 0);
  EXPECT_NE(poses[0]["solver_status"], "free_start");
  // The file written is the one certified.
  if (poses[0]["certified"].get<bool>()) {
    EXPECT_FALSE(exact_check(*w.exact, res.V).colliding);
  }
  // A collision-free input is its own answer: written back unmoved in its own frame (not its
  // decoded encoding, which lies the embedding error away), drift 0, no round run.
  const Vertices free = (w.poses[3].rowwise() + shift).eval();
  ASSERT_FALSE(exact_check(*w.exact, free).colliding);
  const test::BoundedResult rf = resolve_input(free, "free", "resf");
  ASSERT_EQ(rf.status, 0) << rf.out << rf.err;
  const nlohmann::json fsum = nlohmann::json::parse(rf.out);
  EXPECT_EQ(fsum["free_start_rate"], 1.0);
  EXPECT_EQ(fsum["certified_rate"], 1.0);
  EXPECT_EQ(fsum["certified_by_rounds_rate"], 0.0);
  EXPECT_TRUE(fsum["energy_decrease"].is_null());  // no start collided
  const nlohmann::json fp = nlohmann::json::parse(std::ifstream(out + "/resf/poses.json"))[0];
  EXPECT_EQ(fp["solver_status"], "free_start");
  EXPECT_EQ(fp["rounds"], 0);
  EXPECT_EQ(fp["drift_mm"], 0.0);
  EXPECT_EQ(fp["frame"], "input");
  EXPECT_EQ(read_mesh(out + "/resf/free_in.obj").V, free);  // OBJ keeps doubles exactly
  EXPECT_EQ(read_mesh(out + "/resf/free_out.obj").V, free);
  EXPECT_FALSE(fs::exists(out + "/resf/poses.pending.json"));
}

// --keep-detail: the answer is the input moved by the response's displacement, A + w R per
// vertex (A, B: the decoded answer and start, R = input - B), w = 1 wherever that keeps the
// mesh exactly free; the plain run's A and B (the same solve) give every w back, their mean
// weighted by |R| is poses.json's "detail", and the mesh written is certified by a brute-force
// check.
TEST(Cli, ResolveKeepDetailMovesTheInputByTheResponse) {
  const World& w = world();
  const std::string out = temp("cli_detail");
  // A colliding decoded pose with detail the decoder cannot give back: a small smooth ripple.
  Vertices input = decode(w.colliding.row(1).transpose());
  for (int v = 0; v < input.rows(); ++v)
    input.row(v) += 0.01 * Eigen::RowVector3d(std::sin(7.0 * v), std::cos(5.0 * v), std::sin(3.0 * v + 1));
  const ExactCheck before = exact_check(*w.exact, input);
  ASSERT_TRUE(before.colliding);
  write_obj(out + "/pose.obj", input, w.space->faces());
  const std::string base = "resolve --model " + w.model_dir + " --detector " + w.detector_path + " --input " +
                           out + "/pose.obj --json --out " + out;
  const test::BoundedResult plain = test::run_cli_bounded(base + "/plain"),
                            kept = test::run_cli_bounded(base + "/kept --keep-detail");
  ASSERT_EQ(plain.status, 0) << plain.out << plain.err;
  ASSERT_EQ(kept.status, 0) << kept.out << kept.err;
  const nlohmann::json pp = read_json(out + "/plain/poses.json")[0], kp = read_json(out + "/kept/poses.json")[0];
  ASSERT_TRUE(pp["certified"].get<bool>());
  EXPECT_FALSE(pp.contains("detail"));
  EXPECT_FALSE(nlohmann::json::parse(plain.out)["keep_detail"].get<bool>());
  EXPECT_TRUE(nlohmann::json::parse(kept.out)["keep_detail"].get<bool>());
  const Vertices A = read_mesh(out + "/plain/pose_out.obj").V, B = read_mesh(out + "/plain/pose_in.obj").V;
  const Vertices in = read_mesh(out + "/kept/pose_in.obj").V, res = read_mesh(out + "/kept/pose_out.obj").V;
  EXPECT_EQ(in, input);  // _in.obj is the input itself
  ASSERT_TRUE(kp["certified"].get<bool>());
  EXPECT_EQ(test::brute_force_pairs(res, w.space->faces()), 0);
  // The plain response's answer with the input's detail released where it still collides
  // (A, B: that run's decoded answer and start in the input's frame).
  const DetailAnswer released = keep_input_detail(*w.exact, w.space->faces(), input, B, A, 10);
  ASSERT_TRUE(released.found);
  const auto drift = [&](const Vertices& m) { return (m - input).rowwise().norm().mean(); };
  // The answer kept is that one or the residual response's, whichever moves the input less.
  EXPECT_LE(drift(res), drift(released.mesh) + 1e-12);
  if (kp["by_residual"].get<bool>()) {
    EXPECT_EQ(kp["detail"].get<double>(), 1.0);
  } else {
    EXPECT_EQ(res, released.mesh);
    EXPECT_NEAR(kp["detail"].get<double>(), released.detail, 1e-12);
  }
  // The library function is what the command ran.
  const Resolver resolver(*w.space, *w.net, *w.exact);
  const MatrixXfR zs = w.space->encode({input});
  const InputResponse ir = resolve_keeping_detail(resolver, *w.space, *w.exact, input, zs.data(), 10);
  EXPECT_EQ(ir.mesh, res);
  EXPECT_EQ(ir.by_residual, kp["by_residual"].get<bool>());
  EXPECT_EQ(ir.exact_checks, kp["exact_checks"].get<int>());
  // --detail-rechecks, not --refine-steps, bounds the release rounds (they were one option).
  for (const auto& [flags, refine, rechecks] :
       {std::tuple<std::string, int, int>{" --refine-steps 1", 1, 10}, {" --detail-rechecks 0", 10, 0}}) {
    SCOPED_TRACE(flags);
    const test::BoundedResult k = test::run_cli_bounded(base + "/k --keep-detail" + flags);
    ASSERT_EQ(k.status, 0) << k.out << k.err;
    ResolveOptions o;
    o.refine_steps = refine;
    const Resolver rs(*w.space, *w.net, *w.exact, o);
    const InputResponse want = resolve_keeping_detail(rs, *w.space, *w.exact, input, zs.data(), rechecks);
    EXPECT_EQ(read_mesh(out + "/k/pose_out.obj").V, want.mesh);
    EXPECT_DOUBLE_EQ(read_json(out + "/k/poses.json")[0]["detail"].get<double>(), want.detail);
  }
  // The input's figures, not the decoded start's; drift from the input.
  EXPECT_EQ(kp["pairs_before"], before.pairs);
  EXPECT_EQ(kp["pairs_after"], 0);
  EXPECT_NEAR(kp["drift_mm"].get<double>(), 1000 * (res - input).rowwise().norm().mean(), 1e-9);
  EXPECT_GT(kp["exact_checks"].get<int>(), pp["exact_checks"].get<int>());
  // Only with --input.
  expect_one_line_error("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                        " --random 1 --keep-detail --out " + out + "/r");
}

// resolve --sequence: the frames in order, each colliding frame's fallback heading for the
// previous frame's answer when that mesh is free. The command's answers are the library's
// chain (Resolver::solve(z_t, nullptr, Z_{t-1})) mesh for mesh, poses.json says which frames
// used the given anchor, and summary.json's "sequence" figures are SequenceMotion's of the
// meshes written. Rounds that cannot succeed (one evaluation) make every colliding frame
// fall back. With --smooth the answers are smooth_corrections' of those meshes.
TEST(Cli, ResolveSequenceAnchorsEachFrameAtThePreviousAnswer) {
  const World& w = world();
  const std::string dir = temp("cli_sequence");
  ResolveOptions o;
  o.max_rounds = 1;
  o.max_iterations = 1;
  const Resolver resolver(*w.space, *w.net, *w.exact, o);
  // Frame 0 the anchor (free), then a path between two colliding codes.
  std::vector<Eigen::VectorXf> frames{resolver.anchor()};
  const Eigen::VectorXf c0 = w.colliding.row(0).transpose(), c1 = w.colliding.row(1).transpose();
  for (int k = 0; k <= 5; ++k) frames.push_back(c0 + (float(k) / 5) * (c1 - c0));
  {
    std::ofstream f(dir + "/codes.txt");
    for (const Eigen::VectorXf& z : frames) {
      for (int k = 0; k < z.size(); ++k) f << (k ? " " : "") << std::setprecision(9) << z[k];
      f << "\n";
    }
  }
  const std::string base = "resolve --model " + w.model_dir + " --detector " + w.detector_path + " --latent " +
                           dir + "/codes.txt --rounds 1 --max-iterations 1 --json";
  const test::BoundedResult r = test::run_cli_bounded(base + " --sequence --smooth 0 --out " + dir + "/seq");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const nlohmann::json sum = nlohmann::json::parse(r.out);
  const nlohmann::json poses = read_json(dir + "/seq/poses.json");
  ASSERT_EQ(poses.size(), frames.size());
  Eigen::VectorXf previous;
  SequenceMotion motion;
  int given = 0;
  for (size_t t = 0; t < frames.size(); ++t) {
    SCOPED_TRACE(t);
    // The codes as the command read them (float32 through 9 digits: exact).
    const ResolveResult want = resolver.solve(frames[t].data(), nullptr, previous.size() ? previous.data() : nullptr);
    const Vertices in = read_mesh(dir + "/seq/" + std::to_string(t) + "_in.obj").V;
    const Vertices out = read_mesh(dir + "/seq/" + std::to_string(t) + "_out.obj").V;
    EXPECT_EQ(out, want.mesh_after);
    EXPECT_EQ(poses[t]["given_anchor"].get<bool>(), want.given_anchor);
    EXPECT_EQ(poses[t]["exact_checks"].get<int>(), want.exact_checks);
    ASSERT_TRUE(want.certified);
    EXPECT_EQ(test::brute_force_pairs(out, w.space->faces()), 0);
    given += want.given_anchor;
    previous = want.Z;
    motion.add(in, out);
  }
  EXPECT_FALSE(poses[0]["given_anchor"].get<bool>());  // no frame before it
  EXPECT_GE(given, 2);
  const nlohmann::json& q = sum["sequence"];
  const SequenceMotion::Summary m = motion.summary();
  EXPECT_EQ(q["frames"], int(frames.size()));
  EXPECT_DOUBLE_EQ(q["given_anchor_rate"].get<double>(), double(given) / double(frames.size()));
  EXPECT_NEAR(q["correction_jump_mm"].get<double>(), 1000 * m.jump_mean, 1e-9);
  EXPECT_NEAR(q["correction_jump_mm_median"].get<double>(), 1000 * m.jump_median, 1e-9);
  EXPECT_NEAR(q["correction_jump_mm_max"].get<double>(), 1000 * m.jump_max, 1e-9);
  EXPECT_EQ(q["correction_jump_max_id"], std::to_string(m.jump_max_frame));
  EXPECT_NEAR(q["acceleration_in_mm"].get<double>(), 1000 * m.acceleration_in, 1e-9);
  EXPECT_NEAR(q["acceleration_out_mm"].get<double>(), 1000 * m.acceleration_out, 1e-9);
  EXPECT_GT(m.jump_mean, 0);
  // The per-frame figure: both series, one marker per frame (jumps from frame 1).
  // The markers (class="pt") of an SVG file.
  const auto markers_in = [](const std::string& path) {
    std::ifstream in(path);
    const std::string svg((std::istreambuf_iterator<char>(in)), {});
    size_t n = 0;
    for (size_t at = svg.find("class=\"pt\""); at != std::string::npos; at = svg.find("class=\"pt\"", at + 1)) ++n;
    return n;
  };
  EXPECT_EQ(markers_in(dir + "/seq/fig_sequence.svg"), 2 * frames.size() - 1);
  // Without --sequence: no "sequence", no "given_anchor", every frame on its own.
  const test::BoundedResult alone = test::run_cli_bounded(base + " --out " + dir + "/alone");
  ASSERT_EQ(alone.status, 0) << alone.out << alone.err;
  EXPECT_FALSE(nlohmann::json::parse(alone.out).contains("sequence"));
  const nlohmann::json ap = read_json(dir + "/alone/poses.json");
  EXPECT_FALSE(ap[0].contains("given_anchor"));
  EXPECT_FALSE(fs::exists(dir + "/alone/fig_sequence.svg"));
  EXPECT_EQ(read_mesh(dir + "/alone/6_out.obj").V, resolver.solve(frames[6].data()).mesh_after);
  // Figures with nothing to be taken over are null: jumps need 2 frames, accelerations 3.
  for (int count : {1, 2}) {
    SCOPED_TRACE(count);
    const std::string few = dir + "/few" + std::to_string(count);
    {
      std::ofstream f(few + ".txt");
      for (int t = 0; t < count; ++t) {
        for (int k = 0; k < frames[size_t(t) + 1].size(); ++k) f << (k ? " " : "") << std::setprecision(9) << frames[size_t(t) + 1][k];
        f << "\n";
      }
    }
    const test::BoundedResult fr = test::run_cli_bounded("resolve --model " + w.model_dir + " --detector " +
                                                         w.detector_path + " --latent " + few + ".txt --sequence --out " + few);
    ASSERT_EQ(fr.status, 0) << fr.out << fr.err;
    const nlohmann::json fq = read_json(few + "/summary.json")["sequence"];
    EXPECT_EQ(fq["frames"], count);
    EXPECT_EQ(fq["correction_jump_mm"].is_null(), count < 2);
    EXPECT_EQ(fq["correction_jump_max_id"].is_null(), count < 2);
    EXPECT_TRUE(fq["acceleration_out_mm"].is_null());
    EXPECT_TRUE(fq["acceleration_in_mm"].is_null());
    EXPECT_NE(fr.out.find("sequence of " + std::to_string(count) + " frame"), std::string::npos) << fr.out;
    EXPECT_EQ(fr.out.find("acceleration"), std::string::npos) << fr.out;
  }
  EXPECT_FALSE(q.contains("smooth"));
  EXPECT_FALSE(poses[0].contains("smoothed"));
  // --smooth: the library's filter (response/sequence.h) of the meshes the --smooth 0 run
  // wrote, every answer free by brute force; poses.json and summary.json of the smoothed
  // answers, the figures before smoothing those of the run above.
  {
    // --smooth 1 is --sequence's default.
    const test::BoundedResult sr = test::run_cli_bounded(base + " --sequence --out " + dir + "/smooth");
    ASSERT_EQ(sr.status, 0) << sr.out << sr.err;
    std::vector<Vertices> ins, outs;
    for (size_t t = 0; t < frames.size(); ++t) {
      ins.push_back(read_mesh(dir + "/seq/" + std::to_string(t) + "_in.obj").V);
      outs.push_back(read_mesh(dir + "/seq/" + std::to_string(t) + "_out.obj").V);
    }
    const SmoothedSequence want = smooth_corrections(*w.exact, ins, outs, std::vector<bool>(frames.size(), true));
    ASSERT_GE(want.frames_changed, 1);
    const nlohmann::json sp = read_json(dir + "/smooth/poses.json");
    SequenceMotion smoothed;
    for (size_t t = 0; t < frames.size(); ++t) {
      SCOPED_TRACE(t);
      const Vertices out = read_mesh(dir + "/smooth/" + std::to_string(t) + "_out.obj").V;
      EXPECT_EQ(out, want.answers[t]);
      EXPECT_EQ(test::brute_force_pairs(out, w.space->faces()), 0);
      EXPECT_EQ(sp[t]["smoothed"].get<bool>(), bool(want.changed[t]));
      EXPECT_EQ(sp[t]["exact_checks"].get<int>(), poses[t]["exact_checks"].get<int>() + want.exact_checks[t]);
      EXPECT_NEAR(sp[t]["drift_mm"].get<double>(), 1000 * mean_displacement(ins[t], out), 1e-9);
      EXPECT_TRUE(sp[t]["certified"].get<bool>());
      smoothed.add(ins[t], out);
    }
    const nlohmann::json ss = nlohmann::json::parse(sr.out);
    const nlohmann::json& sq = ss["sequence"];
    EXPECT_NEAR(sq["correction_jump_mm"].get<double>(), 1000 * smoothed.summary().jump_mean, 1e-9);
    EXPECT_NEAR(sq["acceleration_out_mm"].get<double>(), 1000 * smoothed.summary().acceleration_out, 1e-9);
    EXPECT_EQ(sq["smooth"]["frames_changed"], want.frames_changed);
    EXPECT_EQ(sq["smooth"]["exact_checks"], want.total_checks);
    EXPECT_EQ(sq["smooth"]["passes"], 10);
    EXPECT_EQ(sq["smooth"]["release_rechecks"], 3);
    EXPECT_DOUBLE_EQ(sq["smooth"]["correction_jump_mm_unsmoothed"].get<double>(), q["correction_jump_mm"].get<double>());
    EXPECT_DOUBLE_EQ(sq["smooth"]["acceleration_out_mm_unsmoothed"].get<double>(), q["acceleration_out_mm"].get<double>());
    double total = 0;
    for (size_t t = 0; t < frames.size(); ++t) total += sp[t]["drift_mm"].get<double>();
    EXPECT_NEAR(ss["drift_mm"].get<double>(), total / double(frames.size()), 1e-9);
    // The figure gets the correction before smoothing as a third series.
    EXPECT_EQ(markers_in(dir + "/smooth/fig_sequence.svg"), 3 * frames.size() - 1);
    // Only with --sequence (--smooth 0 alone is accepted), and SIGMA >= 0.
    expect_one_line_error(base + " --smooth 1 --out " + dir + "/r");
    EXPECT_EQ(test::run_cli_bounded(base + " --smooth 0 --out " + dir + "/r0").status, 0);
    expect_one_line_error(base + " --sequence --smooth -1 --out " + dir + "/r");
    expect_one_line_error(base + " --sequence --smooth 1 --smooth-passes 0 --out " + dir + "/r");
  }
  // Random draws are no sequence.
  expect_one_line_error("resolve --model " + w.model_dir + " --detector " + w.detector_path +
                        " --random 2 --sequence --out " + dir + "/r");
}

// --input with folders and several files (an animation's frames): every mesh resolved in one
// run, in natural order, each exactly as a run of its own would; ids from the file names,
// longer where stems clash; one file given twice or a folder without meshes is refused.
TEST(Cli, ResolveInputFoldersResolveEveryMeshAsAloneRunWould) {
  const World& w = world();
  const std::string out = temp("cli_input_many");
  fs::create_directories(out + "/seq");
  fs::create_directories(out + "/other");
  const Vertices c0 = decode(w.colliding.row(0).transpose()), c1 = decode(w.colliding.row(1).transpose());
  ASSERT_TRUE(exact_check(*w.exact, c0).colliding);
  ASSERT_TRUE(exact_check(*w.exact, c1).colliding);
  ASSERT_FALSE(exact_check(*w.exact, w.poses[3]).colliding);
  write_obj(out + "/seq/frame_2.obj", c0, w.space->faces());
  write_obj(out + "/seq/frame_10.obj", c1, w.space->faces());
  write_obj(out + "/seq/frame_3.obj", w.poses[3], w.space->faces());
  { std::ofstream(out + "/seq/notes.txt") << "not a mesh"; }
  write_obj(out + "/other/frame_2.obj", c1, w.space->faces());
  const std::string base = "resolve --model " + w.model_dir + " --detector " + w.detector_path;
  const test::BoundedResult r =
      test::run_cli_bounded(base + " --input " + out + "/seq " + out + "/other/frame_2.obj --out " + out + "/res --json");
  ASSERT_EQ(r.status, 0) << r.out << r.err;
  const nlohmann::json sum = nlohmann::json::parse(r.out);
  EXPECT_EQ(sum["poses"], 4);
  const nlohmann::json poses = nlohmann::json::parse(std::ifstream(out + "/res/poses.json"));
  ASSERT_EQ(poses.size(), 4u);
  const std::vector<std::string> ids = {"seq_frame_2.obj", "frame_3", "frame_10", "other_frame_2.obj"};
  double worst = 0, total = 0;
  for (size_t i = 0; i < ids.size(); ++i) {
    EXPECT_EQ(poses[i]["id"], ids[i]);
    EXPECT_TRUE(fs::exists(out + "/res/" + ids[i] + "_in.obj")) << ids[i];
    EXPECT_TRUE(fs::exists(out + "/res/" + ids[i] + "_out.obj")) << ids[i];
    EXPECT_EQ(poses[i]["frame"], "input");
    worst = std::max(worst, poses[i]["embedding_rms"].get<double>());
    total += poses[i]["embedding_rms"].get<double>();
  }
  EXPECT_EQ(poses[1]["solver_status"], "free_start");
  EXPECT_EQ(read_mesh(out + "/res/frame_3_out.obj").V, w.poses[3]);
  EXPECT_DOUBLE_EQ(sum["embedding_rms"].get<double>(), worst);
  EXPECT_NEAR(sum["embedding_rms_mean"].get<double>(), total / 4, 1e-12);
  // Each answer is the one a run of that file alone gives, byte for byte.
  auto bytes = [](const std::string& f) {
    std::ifstream in(f, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const test::BoundedResult one =
      test::run_cli_bounded(base + " --input " + out + "/seq/frame_10.obj --out " + out + "/one --json");
  ASSERT_EQ(one.status, 0) << one.out << one.err;
  EXPECT_EQ(bytes(out + "/one/frame_10_out.obj"), bytes(out + "/res/frame_10_out.obj"));
  EXPECT_EQ(bytes(out + "/one/frame_10_in.obj"), bytes(out + "/res/frame_10_in.obj"));
  const nlohmann::json p1 = nlohmann::json::parse(std::ifstream(out + "/one/poses.json"))[0];
  EXPECT_EQ(p1["iterations"], poses[2]["iterations"]);
  EXPECT_EQ(p1["certified"], poses[2]["certified"]);
  // Ids name files and poses.json entries one to one: names that are not UTF-8 ("\xff.obj"),
  // "." and ".." stems ("..obj", "...obj") and distinct files p/x.obj in two folders named p
  // get ids that are valid UTF-8, plain and unique; "file" names each input.
  fs::create_directories(out + "/odd");
  fs::create_directories(out + "/d1/p");
  fs::create_directories(out + "/d2/p");
  for (const std::string& name : {std::string("\xff.obj"), std::string("\xfe.obj"), std::string("..obj"), std::string("...obj")})
    write_obj(out + "/odd/" + name, w.poses[3], w.space->faces());
  write_obj(out + "/d1/p/x.obj", w.poses[3], w.space->faces());
  write_obj(out + "/d2/p/x.obj", w.poses[3], w.space->faces());
  const test::BoundedResult odd = test::run_cli_bounded(base + " --input " + out + "/odd " + out + "/d1/p/x.obj " + out +
                                                        "/d2/p/x.obj --out " + out + "/odd_res --json");
  ASSERT_EQ(odd.status, 0) << odd.out << odd.err;
  const nlohmann::json odd_poses = nlohmann::json::parse(std::ifstream(out + "/odd_res/poses.json"));
  ASSERT_EQ(odd_poses.size(), 6u);
  std::set<std::string> odd_ids, odd_files;
  for (const auto& p : odd_poses) {
    const std::string id = p["id"];
    odd_ids.insert(id);
    odd_files.insert(p["file"].get<std::string>());
    EXPECT_NE(id, ".");
    EXPECT_NE(id, "..");
    EXPECT_EQ(id.find('\xef'), std::string::npos) << "no U+FFFD in an id";
    EXPECT_TRUE(fs::exists(out + "/odd_res/" + id + "_out.obj")) << id;
  }
  // ("_" numbered is "__2": a repeated name gets "_2" appended.)
  EXPECT_EQ(odd_ids, (std::set<std::string>{"_", "__2", "input", "input_2", "p_x.obj", "p_x.obj_2"}));
  EXPECT_EQ(odd_files.size(), 5u) << "the two non-UTF-8 names read alike in JSON; the rest differ";
  // The answers never replace an input: the --out folder as an input folder, or an input file
  // that an answer's name would replace (walk.obj's answer is walk_out.obj).
  fs::create_directories(out + "/u");
  write_obj(out + "/u/walk.obj", c0, w.space->faces());
  write_obj(out + "/u/walk_out.obj", c1, w.space->faces());
  const std::string walk_out = bytes(out + "/u/walk_out.obj");
  expect_one_line_error(base + " --input " + out + "/u --out " + out + "/u");
  expect_one_line_error(base + " --input " + out + "/u/walk.obj " + out + "/u/walk_out.obj --out " + out + "/u");
  const CmdResult repl = cli(base + " --input " + out + "/u/walk.obj " + out + "/u/walk_out.obj --out " + out + "/u");
  EXPECT_NE(repl.out.find("would be replaced by"), std::string::npos) << repl.out;
  EXPECT_EQ(bytes(out + "/u/walk_out.obj"), walk_out);
  EXPECT_FALSE(fs::exists(out + "/u/poses.json"));
  // With two detectors, each detector's folder (DIR/<stem>) is an output folder too; and a
  // file stem too long for ID_out.obj is cut (a file name holds 255 bytes).
  const std::string stem = fs::path(w.detector_path).stem().string();
  fs::create_directories(out + "/two/" + stem);
  fs::copy_file(w.detector_path, out + "/d2.pt", fs::copy_options::overwrite_existing);
  write_obj(out + "/two/" + stem + "/walk.obj", c0, w.space->faces());
  expect_one_line_error(base + " --detector " + out + "/d2.pt --input " + out + "/two/" + stem + " --out " + out + "/two");
  EXPECT_FALSE(fs::exists(out + "/two/" + stem + "/walk_out.obj"));
  fs::create_directories(out + "/long");
  const std::string long_stem(230, 'a');
  write_obj(out + "/long/" + long_stem + ".obj", w.poses[3], w.space->faces());
  const test::BoundedResult lr = test::run_cli_bounded(base + " --input " + out + "/long --out " + out + "/long_res --json");
  ASSERT_EQ(lr.status, 0) << lr.out << lr.err;
  EXPECT_TRUE(fs::exists(out + "/long_res/" + std::string(200, 'a') + "_out.obj"));
  // Refused before any work: a file given twice (through its folder), a folder of no meshes.
  expect_one_line_error(base + " --input " + out + "/seq " + out + "/seq/frame_3.obj --out " + out + "/twice");
  EXPECT_FALSE(fs::exists(out + "/twice/poses.json"));
  fs::create_directories(out + "/empty");
  expect_one_line_error(base + " --input " + out + "/empty --out " + out + "/none");
  expect_one_line_error(base + " --input " + out + "/nothing_here --out " + out + "/none");
}

TEST(Cli, ResolveErrorsAreOneLine) {
  const World& w = world();
  const std::string dir = temp("cli_errors");
  const std::string base = "resolve --model " + w.model_dir + " --detector " + w.detector_path;
  expect_one_line_error(base + " --out " + dir + "/a");                           // no start
  expect_one_line_error(base + " --random 2 --input x.obj --out " + dir + "/a");  // both
  expect_one_line_error(base + " --input " + dir + "/missing.obj --out " + dir + "/a");
  expect_one_line_error("resolve --model " + dir + "/nomodel --detector " + w.detector_path +
                        " --random 1 --out " + dir + "/a");
  expect_one_line_error(base + " --random 1 --algorithm newton --out " + dir + "/a");
  expect_one_line_error(base + " --random 1 --metric euclid --out " + dir + "/m");
  expect_one_line_error(base + " --random 1 --threshold 2 --out " + dir + "/a");
  // A mesh of another topology.
  Vertices V(3, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  Faces F(1, 3);
  F << 0, 1, 2;
  write_obj(dir + "/tri.obj", V, F);
  expect_one_line_error(base + " --input " + dir + "/tri.obj --out " + dir + "/a");
  // The model's counts but another face list: the message names the first differing face.
  Faces swapped = w.space->faces();
  swapped.row(2).swap(swapped.row(5));
  write_obj(dir + "/swapped.obj", w.poses[0], swapped);
  const CmdResult sw = cli(base + " --input " + dir + "/swapped.obj --out " + dir + "/a");
  EXPECT_NE(sw.out.find("swapped.obj: face 2 is"), std::string::npos) << sw.out;
  expect_one_line_error(base + " --input " + dir + "/swapped.obj --out " + dir + "/a");
  // A detector for another latent size.
  LabelledSamples s;
  s.zall = MatrixXfR::Random(20, 6);
  s.domain_energy = MatrixXfR::Zero(20, 2);
  s.energy = Eigen::VectorXd::Zero(20);
  s.pairs = Eigen::VectorXi::Zero(20);
  s.colliding = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Zero(20);
  s.colliding[0] = 1;
  s.energy[0] = 1e-3;
  s.pairs[0] = 1;
  s.domain_energy(0, 0) = 1e-3f;
  DetectorNetOptions d;
  d.cse_hidden = {8, 8, 8};
  d.cp_hidden = {8, 8, 8, 8};
  d.classifier_hidden = {4, 4};
  d.epochs = 1;
  CollisionDetectorNet::train(s, 2, d).save(dir + "/other.pt");
  expect_one_line_error("resolve --model " + w.model_dir + " --detector " + dir +
                        "/other.pt --random 1 --out " + dir + "/a");
  // Too few colliding codes in the allowed draws.
  expect_one_line_error(base + " --random 5 --max-draws 2 --out " + dir + "/a");
  // Seeds are integers from 0 to 2^64 - 1 (CLI11 alone read -1 and 2^64 as 2^64 - 1), counts
  // are positive.
  for (const std::string bad : {"--seed -1", "--seed 18446744073709551616", "--seed 1.5",
                                "--threads 0", "--max-draws 0"}) {
    const CmdResult e = cli(base + " --random 1 " + bad + " --out " + dir + "/s");
    expect_one_line_error(base + " --random 1 " + bad + " --out " + dir + "/s");
    EXPECT_NE(e.out.find("expected a"), std::string::npos) << bad << ": " << e.out;
  }
  // A truncated model.json: file, line and "malformed JSON" (was nlohmann's raw text).
  {
    const std::string bad = dir + "/badmodel";
    fs::copy(w.model_dir, bad, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
    std::string text;
    {
      std::ifstream f(bad + "/model.json");
      text.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
    }
    std::ofstream(bad + "/model.json", std::ios::trunc) << text.substr(0, text.size() / 2);
    const std::string args = "resolve --model " + bad + " --detector " + w.detector_path + " --random 1 --out " + dir + "/b";
    const CmdResult e = cli(args);
    expect_one_line_error(args);
    EXPECT_NE(e.out.find("model.json:"), std::string::npos) << e.out;
    EXPECT_NE(e.out.find("malformed JSON"), std::string::npos) << e.out;
    EXPECT_EQ(e.out.find("[json.exception"), std::string::npos) << e.out;
  }
  // --out naming an existing file: said so, in one line (was std::filesystem's raw text).
  std::ofstream(dir + "/afile") << "x";
  const CmdResult f = cli(base + " --random 1 --out " + dir + "/afile");
  expect_one_line_error(base + " --random 1 --out " + dir + "/afile");
  EXPECT_NE(f.out.find("a file of that name exists"), std::string::npos) << f.out;
  // A --latent number beyond float32 is named as such (it is finite as a double).
  {
    std::ofstream f(dir + "/huge.txt");
    for (int k = 0; k < w.space->latent_dim(); ++k) f << (k ? " " : "") << (k == 2 ? "1e300" : "0.1");
    f << "\n";
  }
  const CmdResult h = cli(base + " --latent " + dir + "/huge.txt --out " + dir + "/h");
  expect_one_line_error(base + " --latent " + dir + "/huge.txt --out " + dir + "/h");
  EXPECT_NE(h.out.find("huge.txt:1: coordinate 2 (1e300) is out of the float32 range"), std::string::npos)
      << h.out;
}

// Every input a command reads, named as a FIFO, is refused at once in one line: plain open()
// of a FIFO waits for a writer, and commands hung forever on one (session-27 and -28 audits:
// a mesh, the HDF5 samples, each file of a model folder, a detector, a file of codes).
TEST(Cli, FifoInputsAreRefusedAtOnce) {
  const World& w = world();
  const std::string dir = temp("cli_fifo");
  const std::string data = dir + "/d.h5";
  const CmdResult aug = cli("augment --model " + w.model_dir + " --samples 16 --seed 3 --out " + data);
  ASSERT_EQ(aug.status, 0) << aug.out;
  const auto fifo = [&](const std::string& path) {
    fs::remove(path);
    EXPECT_EQ(::mkfifo(path.c_str(), 0600), 0) << path;
    return path;
  };
  const std::string out = " --out " + dir + "/o";
  const std::string resolve = "resolve --model " + w.model_dir + " --detector " + w.detector_path;
  const std::string evaluate = "evaluate --model " + w.model_dir + " --detector " + w.detector_path;
  std::vector<std::string> commands = {
      resolve + " --input " + fifo(dir + "/pose.obj") + out,
      resolve + " --latent " + fifo(dir + "/codes.txt") + out,
      "resolve --model " + w.model_dir + " --detector " + fifo(dir + "/det.pt") + " --random 1" + out,
      evaluate + " --data " + fifo(dir + "/data.h5"),
      "merge " + fifo(dir + "/shard.h5") + " --out " + dir + "/merged.h5",
      "train-detector --model " + w.model_dir + " --data " + data + " --epochs 1 --init " + dir + "/det.pt --out " +
          dir + "/t.pt",
  };
  // Each file of a model folder in turn: what resolve (PoseSpace::load) and evaluate (the
  // detector's sizes and the fingerprints) read.
  for (const std::string name : {"model.json", "embedding.pt", "scaling.bin", "reference.obj"}) {
    const std::string m = dir + "/model_" + name;
    fs::copy(w.model_dir, m, fs::copy_options::recursive);
    fifo(m + "/" + name);
    commands.push_back("resolve --model " + m + " --detector " + w.detector_path + " --random 1" + out);
    commands.push_back("evaluate --model " + m + " --detector " + w.detector_path + " --data " + data);
  }
  // Sanitizer builds start slower and hold shadow memory (as in test_cli_malformed.cpp).
#if defined(__SANITIZE_ADDRESS__)
  const double timeout_s = 120;
  const long max_mb = 2048;
#else
  const double timeout_s = 30;
  const long max_mb = 512;
#endif
  for (const std::string& c : commands) {
    const auto r = test::expect_bounded_one_line_error(c, "a FIFO input", timeout_s, max_mb);
    EXPECT_NE(r.err.find("not a regular file"), std::string::npos) << c << ": " << r.err;
  }
}
