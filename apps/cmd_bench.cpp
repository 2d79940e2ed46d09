// The paper's Table 3 in one run:
//   lcollision bench-detect --model MODEL_DIR --detector DETECTOR [--compare D2 ...]
//                           [--samples 15000] [--seed S] [--batch 500] [--fcl-samples 1000]
//                           [--defer-band LO HI | --calibration FILE.h5] [--json]
// For the same latent samples (uniform in the model's 1.2x box): the learned detector on one
// core in batches, against exact detection by (a) FCL as the paper used it (the model
// collided with itself through the public API), (b) FCL with a self-traversal and (c) our
// exact detector, all on one core. Exact times are per pose, from meshes (decode excluded)
// and from latent codes (decode added); the FCL baselines run on the first --fcl-samples
// poses (FCL as the paper used it takes ~64 ms per SCAPE pose) and are scaled per pose.
// Also: the network's FLOP count, the machine's sgemm rate measured in the same run, the
// share of it the detector reaches, and the detector's accuracy on these samples against
// the exact labels (an independent uniform test set when the seed differs from augment's).
// --defer-band LO HI adds the cascade (nn/cascade.h), run end to end on the same codes in
// batches of --batch: every code through the network, those with LO <= P < HI decoded and
// checked exactly (collides: the first pair answers), the rest answered by the network; its
// time, speed-ups against exact detection from codes (full detect, and the yes/no query
// collides, timed per pose in the exact loop) and accuracy against the exact labels.
#include <algorithm>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli_checks.h"
#include "collision/fcl_baseline.h"
#include "collision/self_collision.h"
#include "commands.h"
#include "detector_cli.h"
#include "mesh/errors.h"
#include "nn/cascade.h"
#include "nn/detector.h"
#include "nn/pose_space.h"
#include "progress.h"

namespace lcol::cli {
namespace {

struct BenchCli {
  std::string model, detector;
  std::vector<std::string> compare;  // more detectors timed and scored on the same samples
  long long samples = 15000, fcl_samples = 1000;
  unsigned long long seed = 12345;
  int batch = 500, repeats = 3;
  std::vector<double> defer_band;  // --defer-band LO HI: the cascade (evaluate's "defer")
  std::string calibration;         // --calibration FILE: the cascade with the band chosen there
  bool json = false;
};

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void run_bench(const BenchCli& c) {
  if (!c.calibration.empty() && !c.defer_band.empty())
    throw InvalidArgument("bench-detect: --calibration and --defer-band both give the band; pass one");
  const bool cascade = !c.defer_band.empty() || !c.calibration.empty();
  if (!c.defer_band.empty())  // the band's checks up front (InvalidArgument before any work)
    apply_deferral_band(Eigen::VectorXf(), Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>(),
                        c.defer_band.at(0), c.defer_band.at(1));
  set_detector_threads(1);
  ModelFingerprint model_fp;
  const PoseSpace space = PoseSpace::load(c.model, model_fp);
  const CollisionDetectorNet net =
      CollisionDetectorNet::load(c.detector, space.latent_dim(), space.embedding().z0());
  check_detector_model(net, c.detector, c.model, &model_fp);
  std::array<double, 2> band{0, 0};
  std::optional<CalibratedBand> cal;
  if (!c.calibration.empty()) {
    cal = calibrated_band(net, c.calibration, model_dims(space, c.model, model_fp), EvaluateOptions{});
    band = {cal->lo, cal->hi};
  } else if (cascade) {
    band = {c.defer_band.at(0), c.defer_band.at(1)};
  }
  std::vector<CollisionDetectorNet> others;
  for (const std::string& path : c.compare) {
    others.push_back(CollisionDetectorNet::load(path, space.latent_dim(), space.embedding().z0()));
    check_detector_model(others.back(), path, c.model, &model_fp);
  }
  const MatrixXfR Z = space.box().sample(c.seed, 0, c.samples);
  const std::int64_t M = Z.rows();

  // Learned: batches of c.batch codes, best of c.repeats passes over all samples.
  // With --compare, the detectors take turns within each repeat (the same machine state).
  auto time_detector = [&](const CollisionDetectorNet& d, Eigen::VectorXf& p) {
    const auto t0 = Clock::now();
    for (std::int64_t b = 0; b < M; b += c.batch) {
      const std::int64_t n = std::min<std::int64_t>(c.batch, M - b);
      p.segment(b, n) = d.probabilities(Z.middleRows(b, n));
    }
    return seconds_since(t0);
  };
  Eigen::VectorXf prob(M);
  double learned_s = INFINITY;
  std::vector<Eigen::VectorXf> other_prob(others.size(), Eigen::VectorXf(M));
  std::vector<double> other_s(others.size(), INFINITY);
  for (int r = 0; r < c.repeats; ++r) {
    learned_s = std::min(learned_s, time_detector(net, prob));
    for (size_t k = 0; k < others.size(); ++k)
      other_s[k] = std::min(other_s[k], time_detector(others[k], other_prob[k]));
  }
  const double sgemm = measure_sgemm_gflops();
  const double flops = double(net.flops_per_sample());
  const double learned_rate = double(M) / learned_s;
  const double achieved = flops * learned_rate / 1e9;

  // Exact, one pose at a time on this thread: decode, ours, then FCL on the first poses.
  const SelfCollisionDetector ours(space.faces(), space.reference());
  const std::int64_t nf = std::min<std::int64_t>(c.fcl_samples, M);
  double decode_s = 0, ours_s = 0, any_s = 0, paper_s = 0, self_s = 0;
  std::int64_t colliding = 0, agree = 0, fn = 0, fp = 0, fcl_disagree = 0;
  std::vector<std::int64_t> o_agree(others.size(), 0), o_fn(others.size(), 0), o_fp(others.size(), 0);
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> truths(M);
  Progress progress("bench-detect exact", M, "poses");
  for (std::int64_t i = 0; i < M; ++i) {
    auto t0 = Clock::now();
    const Vertices V = space.decode_one(Z.row(i).data());
    const double t_decode = seconds_since(t0);
    decode_s += t_decode;
    t0 = Clock::now();
    const CollisionResult r = ours.detect(V);
    const double t_ours = seconds_since(t0);
    ours_s += t_ours;
    t0 = Clock::now();
    const bool any = ours.collides(V);  // the yes/no query (a cascade's exact step)
    any_s += seconds_since(t0);
    const bool truth = r.colliding(), said = prob[i] >= 0.5f;  // evaluate's rule (P >= 0.5)
    if (any != truth) throw Error("bench-detect: collides() and detect() disagree on sample " + std::to_string(i));
    truths[i] = truth;
    colliding += truth;
    agree += truth == said;
    fn += truth && !said;
    fp += !truth && said;
    for (size_t k = 0; k < others.size(); ++k) {
      const bool s2 = other_prob[k][i] >= 0.5f;
      o_agree[k] += truth == s2;
      o_fn[k] += truth && !s2;
      o_fp[k] += !truth && s2;
    }
    if (i < nf) {
      t0 = Clock::now();
      const auto a = fcl_paper_self_collisions(V, space.faces());
      paper_s += seconds_since(t0);
      t0 = Clock::now();
      const auto b = fcl_self_traversal_collisions(V, space.faces());
      self_s += seconds_since(t0);
      fcl_disagree += (a != r.pairs) + (b != r.pairs);
    }
    progress.add();
    progress.draw();
  }
  progress.finish();
  const double per_ours = ours_s / M, per_any = any_s / M, per_decode = decode_s / M;
  const double per_paper = nf ? paper_s / nf : NAN, per_self = nf ? self_s / nf : NAN;
  const double per_learned = learned_s / M;
  auto speed = [&](double per_pose, bool with_decode) {
    return (per_pose + (with_decode ? per_decode : 0.0)) / per_learned;
  };
  nlohmann::ordered_json js = {
      {"samples", M},
      {"seed", c.seed},
      {"batch", c.batch},
      {"threads", 1},
      {"vertices", space.reference().rows()},
      {"faces", space.faces().rows()},
      {"learned_s", learned_s},
      {"learned_samples_per_s", learned_rate},
      {"learned_us_per_sample", 1e6 * per_learned},
      {"flops_per_sample", flops},
      {"learned_gflops", achieved},
      {"sgemm_gflops", sgemm},
      {"roofline_share", achieved / sgemm},
      {"decode_s", decode_s},
      {"decode_ms_per_pose", 1e3 * per_decode},
      {"fcl_samples", nf},
      {"exact",
       {{"ours_s", ours_s},
        {"fcl_paper_s", per_paper * M},
        {"fcl_self_s", per_self * M},
        {"ours_ms_per_pose", 1e3 * per_ours},
        {"ours_yes_no_ms_per_pose", 1e3 * per_any},
        {"fcl_paper_ms_per_pose", 1e3 * per_paper},
        {"fcl_self_ms_per_pose", 1e3 * per_self}}},
      {"speedup_from_meshes",
       {{"ours", speed(per_ours, false)},
        {"fcl_paper", speed(per_paper, false)},
        {"fcl_self", speed(per_self, false)}}},
      {"speedup_from_latent",
       {{"ours", speed(per_ours, true)},
        {"fcl_paper", speed(per_paper, true)},
        {"fcl_self", speed(per_self, true)}}},
      {"fcl_pair_disagreements", fcl_disagree},
      {"accuracy",
       {{"collision_share", double(colliding) / M},
        {"classify", double(agree) / M},
        {"fp_rate", double(fp) / M},
        {"fn_rate", double(fn) / M}}},
      {"notes",
       "one core for everything; exact times per pose, FCL times from the first fcl_samples "
       "poses scaled to all; from_latent adds the decode (ACAP + sparse solve) to the exact "
       "detectors; learned: best of repeats passes; accuracy against our exact labels"}};
  // --compare: each detector beside the main one, on the same samples and labels.
  nlohmann::ordered_json cmp = nlohmann::ordered_json::array();
  for (size_t k = 0; k < others.size(); ++k) {
    const double f = double(others[k].flops_per_sample());
    cmp.push_back({{"detector", c.compare[k]},
                   {"learned_s", other_s[k]},
                   {"learned_us_per_sample", 1e6 * other_s[k] / M},
                   {"flops_per_sample", f},
                   {"learned_gflops", f * M / other_s[k] / 1e9},
                   // > 1: this detector is faster than the main one by that factor.
                   {"speed_ratio", learned_s / other_s[k]},
                   {"flops_ratio", flops / f},
                   {"classify", double(o_agree[k]) / M},
                   {"fp_rate", double(o_fp[k]) / M},
                   {"fn_rate", double(o_fn[k]) / M},
                   // Accuracy points lost against the main detector (negative: gained).
                   {"classify_loss_points", 100.0 * double(agree - o_agree[k]) / M}});
  }
  if (!others.empty()) js["compare"] = cmp;
  if (cascade) {
    // The cascade run end to end in batches, its answers scored against the exact labels
    // (and its counts checked against apply_deferral_band's, the rule evaluate reports).
    CascadeOptions co;
    co.lo = band[0];
    co.hi = band[1];
    const CascadeDetector cd(net, space, co);
    double net_s = 0, exact_s = 0;
    std::int64_t deferred = 0, cfp = 0, cfn = 0;
    const auto t0 = Clock::now();
    for (std::int64_t b = 0; b < M; b += c.batch) {
      const std::int64_t n = std::min<std::int64_t>(c.batch, M - b);
      const CascadeResult r = cd.detect(Z.middleRows(b, n));
      net_s += r.network_seconds;
      exact_s += r.exact_seconds;
      deferred += r.deferred_count;
      for (std::int64_t k = 0; k < n; ++k) {
        cfp += r.colliding[k] && !truths[b + k];
        cfn += !r.colliding[k] && truths[b + k];
      }
    }
    const double cascade_s = seconds_since(t0);
    const DeferralOutcome o = apply_deferral_band(prob, truths, co.lo, co.hi);
    if (o.deferred != deferred || o.fp != cfp || o.fn != cfn)
      throw Error("bench-detect: the cascade's answers disagree with its band's counts");
    const double per_cascade = cascade_s / M;
    js["cascade"] = {{"lo", band[0]},
                     {"hi", band[1]},
                     {"deferred", o.deferred},
                     {"deferred_share", o.share},
                     {"s", cascade_s},
                     {"network_s", net_s},
                     {"exact_s", exact_s},
                     {"us_per_sample", 1e6 * per_cascade},
                     // > 1: the cascade is faster than exact detection from codes by that factor
                     // (decode + detect with depths; decode + the yes/no query).
                     {"speedup_vs_ours_from_latent", (per_ours + per_decode) / per_cascade},
                     {"speedup_vs_yes_no_from_latent", (per_any + per_decode) / per_cascade},
                     {"classify", o.classify},
                     // shares of all samples, as bench-detect's other rates
                     {"fp_rate", double(o.fp) / M},
                     {"fn_rate", double(o.fn) / M}};
    if (cal)
      js["cascade"]["calibration"] = {{"file", c.calibration},
                                      {"samples", cal->samples},
                                      {"share", cal->share}};
  }
  if (c.json) {
    std::printf("%s\n", js.dump().c_str());
    return;
  }
  std::printf("bench-detect: %lld samples (%lld vertices), one core\n", (long long)M,
              (long long)space.reference().rows());
  std::printf("  learned detector   %10.3f s  %9.1f samples/s  %6.1f us/sample\n", learned_s,
              learned_rate, 1e6 * per_learned);
  std::printf("    %.3g FLOP/sample = %.1f GFLOP/s of the measured sgemm %.1f GFLOP/s (%.0f%%)\n",
              flops, achieved, sgemm, 100 * achieved / sgemm);
  std::printf("  exact, per pose      from meshes   speed-up   from latent   speed-up\n");
  auto row = [&](const char* name, double per) {
    if (!std::isfinite(per)) {  // not timed (FCL with --fcl-samples 0)
      std::printf("  %-18s %12s  %9s  %12s  %9s\n", name, "not timed", "", "not timed", "");
      return;
    }
    std::printf("  %-18s %9.3f ms  %8.1fx  %9.3f ms  %8.1fx\n", name, 1e3 * per,
                speed(per, false), 1e3 * (per + per_decode), speed(per, true));
  };
  row("FCL (paper's way)", per_paper);
  row("FCL self-traversal", per_self);
  row("ours (exact)", per_ours);
  row("ours, yes/no only", per_any);
  std::printf("  decode %.3f ms per pose; FCL on %lld poses (%lld pair-list disagreements)\n",
              1e3 * per_decode, (long long)nf, (long long)fcl_disagree);
  std::printf("  learned vs exact labels: classify %.1f%%, fp %.1f%%, fn %.1f%% (collision share %.1f%%)\n",
              100.0 * agree / M, 100.0 * fp / M, 100.0 * fn / M, 100.0 * colliding / M);
  for (const auto& o : cmp)
    std::printf("  compare %s: %.1f us/sample (%.2fx faster, %.1fx fewer FLOPs), classify %.1f%% "
                "(%+.2f points), fp %.1f%%, fn %.1f%%\n",
                o["detector"].get<std::string>().c_str(), o["learned_us_per_sample"].get<double>(),
                o["speed_ratio"].get<double>(), o["flops_ratio"].get<double>(),
                100 * o["classify"].get<double>(), -o["classify_loss_points"].get<double>(),
                100 * o["fp_rate"].get<double>(), 100 * o["fn_rate"].get<double>());
  if (cascade) {
    const auto& k = js["cascade"];
    std::printf("  cascade [%.4g, %.4g) to the exact detector: %.1f%% deferred, %.1f us/sample (%.1fx "
                "faster than ours from latent, %.1fx than its yes/no query), classify %.1f%%, fp %.1f%%, "
                "fn %.1f%%\n",
                band[0], band[1], 100 * k["deferred_share"].get<double>(),
                k["us_per_sample"].get<double>(), k["speedup_vs_ours_from_latent"].get<double>(),
                k["speedup_vs_yes_no_from_latent"].get<double>(),
                100 * k["classify"].get<double>(), 100 * k["fp_rate"].get<double>(),
                100 * k["fn_rate"].get<double>());
  }
}

}  // namespace

void register_bench(CLI::App& app) {
  auto c = std::make_shared<BenchCli>();
  CLI::App* b = app.add_subcommand(
      "bench-detect",
      "the paper's Table 3: learned detector vs FCL (paper's way, self-traversal) and our exact "
      "detector on the same latent samples, one core");
  b->add_option("--model", c->model, "model folder from train-embedding")->required();
  b->add_option("--detector", c->detector, "detector file from train-detector")->required();
  b->add_option("--compare", c->compare,
                "another detector (repeatable; e.g. a compact one) timed in turn with --detector "
                "on the same samples and scored against the same exact labels");
  b->add_option("--samples", c->samples, "latent samples (uniform in the 1.2x box)")
      ->capture_default_str()
      ->check(cli::positive_integer(LLONG_MAX));
  b->add_option("--seed", c->seed, "seed of the samples")->capture_default_str()->check(cli::seed_value());
  b->add_option("--batch", c->batch, "learned detector batch size")->capture_default_str()->check(cli::positive_integer());
  b->add_option("--fcl-samples", c->fcl_samples,
                "poses timed with the FCL baselines (the first ones; 0: none)")
      ->capture_default_str()
      ->check(cli::non_negative_integer(LLONG_MAX));
  b->add_option("--repeats", c->repeats, "passes of the learned detector (best counts)")
      ->capture_default_str()
      ->check(cli::positive_integer());
  b->add_option("--defer-band", c->defer_band,
                "LO HI: also time and score the cascade that hands codes with LO <= P < HI to the "
                "exact detector (decode + collides) and answers the rest by the network (evaluate's "
                "defer band), run end to end")
      ->expected(2);
  b->add_option("--calibration", c->calibration,
                "FILE.h5: the cascade with the band evaluate chooses on every sample of this file "
                "(classify >= 97%, fn <= 2%; e.g. active's DETECTOR.calibration.h5)");
  b->add_flag("--json", c->json, "print one JSON object");
  b->callback([c] { run_bench(*c); });
}

}  // namespace lcol::cli
