// Stage 2 commands:
//   lcollision train-detector --model MODEL_DIR --data FILE.h5 --variant V --out DETECTOR ...
//   lcollision evaluate --model MODEL_DIR --detector DETECTOR --data FILE.h5 [--all] [--json]
#include <cmath>
#include <cfloat>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli_checks.h"
#include "cli_io.h"
#include "collision/contacts.h"
#include "commands.h"
#include "data/samples.h"
#include "detector_cli.h"
#include "mesh/errors.h"
#include "nn/detector.h"
#include "nn/pose_space.h"
#include "progress.h"

namespace fs = std::filesystem;

namespace lcol::cli {
namespace {


nlohmann::ordered_json contact_types_json(const std::optional<ContactTypeStats>& c) {
  if (!c) return nullptr;
  return {{"regions", c->regions},
          {"types", c->positives.size()},
          {"samples", c->samples},
          {"types_present", c->types_present},
          {"recall", c->recall},
          {"precision", c->precision},
          {"exact_sets", c->exact_sets},
          {"exact_sets_colliding", c->exact_sets_colliding},
          {"positives", c->positives},
          {"predicted", c->predicted},
          {"hits", c->hits}};
}

// "(3, 17) 41 of 1203 missed, ...": the types with the most missed samples, at most n of them.
std::string worst_contact_types(const ContactTypeStats& c, int n) {
  std::string out;
  for (int i : most_missed_types(c.positives, c.hits, n)) {
    const ContactTypePair ab = contact_type_pair(c.regions, i);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s(%d, %d) %lld of %lld missed", out.empty() ? "" : ", ", ab.a, ab.b,
                  (long long)(c.positives[size_t(i)] - c.hits[size_t(i)]), (long long)c.positives[size_t(i)]);
    out += buf;
  }
  return out;
}

nlohmann::ordered_json evaluation_json(const CollisionDetectorNet& net, const DetectorEvaluation& e,
                                       const std::string& split) {
  const DetectorVariant v = net.variant();
  const bool energy = v == DetectorVariant::Ours || v == DetectorVariant::EntropyPD ||
                      v == DetectorVariant::ND;
  const bool rank = v == DetectorVariant::Ours || v == DetectorVariant::EntropyRank ||
                    v == DetectorVariant::ND;
  auto opt = [](bool on, double x) { return on ? nlohmann::ordered_json(x) : nlohmann::ordered_json(); };
  const auto& c = e.confusion;
  nlohmann::ordered_json bins = nlohmann::ordered_json::array();
  for (const EnergyBin& b : e.misses.bins)
    bins.push_back({{"energy_lo", b.energy_lo}, {"energy_hi", b.energy_hi}, {"colliding", b.colliding},
                    {"missed", b.missed}, {"fn_rate", b.fn_rate}});
  return {{"variant", to_string(v)},
          {"activation", to_string(net.activation())},
          {"pd_target", to_string(net.pd_target())},
          {"split", split},
          {"samples", e.samples},
          {"mse", opt(energy, e.mse)},
          {"mse_norm", opt(energy, e.mse_norm)},
          {"domain_mse_norm", opt(energy && v != DetectorVariant::ND, e.domain_mse_norm)},
          {"rank", opt(energy || rank, e.rank)},
          {"rank_accuracy", opt(energy || rank, e.rank_accuracy)},
          {"rank_pairs", e.rank_pairs},
          {"classify", e.classify},
          {"fp_rate", e.fp_rate},
          {"fn_rate", e.fn_rate},
          {"collision_share", e.collision_share},
          {"confusion", {{c[0][0], c[0][1]}, {c[1][0], c[1][1]}}},
          {"threshold", e.threshold},
          {"auc", e.auc},  // NaN (one class only) is written as null
          {"fn_target", e.fn_target},
          {"fn_target_threshold", e.fn_target_threshold},
          {"fn_target_fp_rate", e.fn_target_fp_rate},
          {"fn_target_classify", e.fn_target_classify},
          // Deferral band (bench-detect --defer-band LO HI times it); infinite ends are null.
          {"defer",
           {{"accuracy_target", e.defer_accuracy},
            {"fn_target", e.fn_target},
            {"confidence", e.defer_confidence},
            {"lo", e.defer_lo},
            {"hi", e.defer_hi},
            {"share", e.defer_share},
            {"classify", e.defer_classify},
            {"fp_rate", e.defer_fp_rate},
            {"fn_rate", e.defer_fn_rate}}},
          // The false negatives by the depth of what they miss (energy quartiles of the
          // colliding samples; depth norm = sqrt(energy), mesh units; NaN is null).
          {"misses",
           {{"colliding", e.misses.colliding},
            {"missed", e.misses.missed},
            {"by_energy", bins},
            {"depth_median", e.misses.depth_median},
            {"missed_depth_median", e.misses.missed_depth_median},
            {"missed_depth_max", e.misses.missed_depth_max},
            {"missed_single_pair", e.misses.missed_single_pair}}},
          // The contact head's types (null without the head or without the samples' types):
          // per type t (collision/contacts.h type_index over R regions) the samples that have
          // it, that are predicted to (p_t >= threshold), and both.
          {"contact_types", contact_types_json(e.contact_types)},
          {"energy_scale", net.energy_scale()},
          {"rank_alpha", net.rank_alpha()},
          {"units", net.pd_target() == PdTarget::Depth
                        ? "mse: squared energy units (mesh units^2)^2; *_norm: energies / energy_scale; "
                          "rank: depth norms sqrt(energy) / sqrt(energy_scale)"
                        : "mse: squared energy units (mesh units^2)^2; *_norm and rank: energies / energy_scale"}};
}

struct TrainCli {
  std::string model, data, variant = "ours", out, activation = "relu";
  DetectorNetOptions det;
  ArchitectureCli arch;
  std::int64_t transfer = 0;
  std::uint64_t transfer_seed = 987654321;
  PretrainingSet pretrain;  // regions 0: the samples' contact regions, else 32
  bool json = false;
  bool distill_given = false;  // --distill on the command line
};

void run_train(TrainCli c) {
  const auto t0 = std::chrono::steady_clock::now();
  c.det.variant = parse_detector_variant(c.variant);
  c.det.activation = parse_activation(c.activation);
  apply_architecture(c.arch, c.det);
  const ModelDims dims = model_dims(c.model);
  check_output_file(c.out, "--out", {c.data}, kTorchMagic, "a detector file");
  const OutputLock out_lock = lock_output_file(c.out);  // another run training into it is refused
  check_detector_file_model(c.det.init, c.model, dims.latent_dim, dims.z0);
  check_detector_file_model(c.det.teacher, c.model, dims.latent_dim, dims.z0);
  if (c.distill_given && c.det.teacher.empty())
    throw InvalidArgument("train-detector: --distill needs --teacher (the detector whose probabilities it weighs)");
  const LabelledSamples s = samples_for(c.data, dims);
  if (c.transfer > 0) {
    if (c.det.teacher.empty())
      throw InvalidArgument("train-detector: --transfer needs --teacher (the transfer codes' only targets)");
    const LatentBox box = LatentBox::load(c.model);
    if (box.lo.size() != dims.latent_dim)
      throw ParseError(c.model + "/model.json", 0, "box has " + std::to_string(box.lo.size()) +
                                                       " coordinates, latent_dim is " + std::to_string(dims.latent_dim));
    c.det.transfer = std::make_shared<const MatrixXfR>(box.sample(c.transfer_seed, 0, c.transfer));
  }
  double target_seconds = 0;
  int pretrain_regions = 0;
  if (c.pretrain.codes > 0) {
    // Unlabelled box codes and the region distances of their decoded meshes (no exact label).
    const auto tp = std::chrono::steady_clock::now();
    ModelFingerprint space_fp;
    const PoseSpace space = PoseSpace::load(c.model, space_fp);
    if (space_fp.current != dims.fingerprint.current) throw_model_changed(c.model);
    Progress tprog("pretraining targets", c.pretrain.codes, "codes");
    PretrainingData pd;
    {
      ProgressTicker ticker(tprog);
      pd = pretraining_data(space, c.pretrain, s.contact_regions > 0 ? s.contact_regions : 32, c.det.threads,
                            [&] { tprog.add(); });
    }
    tprog.finish();
    pretrain_regions = pd.regions;
    c.det.pretrain_codes = std::make_shared<const MatrixXfR>(std::move(pd.codes));
    c.det.pretrain_targets = std::make_shared<const MatrixXfR>(std::move(pd.targets));
    target_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tp).count();
  }
  const fs::path outp(c.out);
  if (outp.has_parent_path()) make_output_folder(outp.parent_path().string(), "--out");
  const std::string checkpoint = c.out + ".checkpoint";
  Progress progress("train-detector", c.det.epochs + (c.pretrain.codes > 0 ? c.det.pretrain_epochs : 0), "epochs");
  DetectorProgress last, last_pre;
  CollisionDetectorNet net =
      CollisionDetectorNet::train(s, dims.z0, c.det, checkpoint, [&](const DetectorProgress& p) {
        (p.pretraining ? last_pre : last) = p;
        progress.add();
        progress.draw();
      });
  progress.finish();
  net.set_model_fingerprint(dims.fingerprint.current);
  net.save(c.out);
  std::error_code ec;
  fs::remove(checkpoint, ec);
  // --train-fraction 1 leaves no validation split: then there are no validation figures.
  const std::optional<DetectorEvaluation> ev = evaluate_validation(net, s);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (c.json) {
    nlohmann::ordered_json js = {{"detector", c.out},
                                 {"train_samples", net.train_indices().size()},
                                 {"variant", to_string(net.variant())},
                                 {"activation", to_string(net.activation())},
                                 {"epochs", c.det.epochs},
                                 {"batch", c.det.batch},
                                 {"train_fraction", c.det.train_fraction},
                                 {"total_abs", c.det.total_abs},
                                 {"seed", c.det.seed},
                                 {"final_loss", last.loss},
                                 {"lr", c.det.lr},
                                 {"lr_final", c.det.lr_final},
                                 {"weight_decay", c.det.weight_decay},
                                 {"cse_hidden", net.options().cse_hidden},
                                 {"cp_hidden", net.options().cp_hidden},
                                 {"classifier_hidden", net.options().classifier_hidden},
                                 {"flops_per_sample", net.flops_per_sample()},
                                 {"init", c.det.init},
                                 {"teacher", c.det.teacher},
                                 {"distill", c.det.teacher.empty() ? nlohmann::ordered_json(nullptr)
                                                                   : nlohmann::ordered_json(c.det.distill)},
                                 {"size", c.arch.size},
                                 {"transfer", c.transfer},
                                 {"clearance_weight", c.det.w_clear},
                                 {"contact_weight", c.det.w_contact},
                                 {"contact_regions", net.contact_regions()},
                                 {"pd_target", to_string(c.det.pd_target)},
                                 {"transfer_seed", c.transfer_seed},
                                 {"pretrain", c.pretrain.codes},
                                 {"pretrain_seed", c.pretrain.seed},
                                 {"pretrain_epochs", c.pretrain.codes > 0 ? c.det.pretrain_epochs : 0},
                                 {"pretrain_regions", pretrain_regions},
                                 {"pretrain_keys", c.pretrain.codes > 0 ? c.pretrain.keys : 0},
                                 {"pretrain_final_mse", last_pre.epoch > 0 ? nlohmann::ordered_json(last_pre.loss)
                                                                           : nlohmann::ordered_json(nullptr)},
                                 {"pretrain_target_seconds", target_seconds},
                                 {"seconds", seconds},
                                 {"validation", ev ? evaluation_json(net, *ev, "validation")
                                                               : nlohmann::ordered_json(nullptr)}};
    std::printf("%s\n", js.dump().c_str());
  } else {
    std::printf("trained %s (%s, %s): %zu training / %zu validation samples, %d epochs, %.1f s\n",
                c.out.c_str(), to_string(net.variant()).c_str(), to_string(net.activation()).c_str(),
                net.train_indices().size(), net.validation_indices().size(), c.det.epochs, seconds);
    std::printf("  layers: CSE %s, CP %s, classifier %s; %lld FLOPs per sample%s%s%s\n",
                widths_string(net.options().cse_hidden).c_str(),
                widths_string(net.options().cp_hidden).c_str(),
                widths_string(net.options().classifier_hidden).c_str(),
                (long long)net.flops_per_sample(),
                c.det.init.empty() ? "" : ("; warm start from " + c.det.init).c_str(),
                c.det.teacher.empty() ? "" : ("; distilled from " + c.det.teacher).c_str(),
                c.transfer > 0 ? (" with " + std::to_string(c.transfer) + " transfer codes").c_str() : "");
    if (c.pretrain.codes > 0)
      std::printf("  pretrained on %lld unlabelled codes (seed %llu; region distances of %d regions, %d keys, "
                  "%.1f s): %d epochs%s\n",
                  (long long)c.pretrain.codes, (unsigned long long)c.pretrain.seed, pretrain_regions,
                  c.pretrain.keys, target_seconds, c.det.pretrain_epochs,
                  last_pre.epoch > 0 ? (", final MSE " + std::to_string(last_pre.loss) + " (standardised)").c_str()
                                     : " (resumed: done before)");
    if (net.contact_regions() > 0)
      std::printf("  contact head: %d regions, %d types (their noisy OR is the classifier), weight %g\n",
                  net.contact_regions(), net.contact_regions() * (net.contact_regions() + 1) / 2,
                  net.options().w_contact);
    if (ev)
      std::printf("  validation: classify %.2f%%, fp %.2f%%, fn %.2f%%, rank %.4g (%.1f%% pairs ordered), "
                  "mse %.4g (normalised %.4g)\n",
                  100 * ev->classify, 100 * ev->fp_rate, 100 * ev->fn_rate, ev->rank,
                  100 * ev->rank_accuracy, ev->mse, ev->mse_norm);
    else
      std::printf("  validation: none (every sample trained on; evaluate --all on an independent test set)\n");
  }
}

struct EvalCli {
  std::string model, detector, data;
  bool all = false, json = false;
  int threads = 1;
  EvaluateOptions eval;
  std::vector<double> defer_band;  // --defer-band LO HI
  std::string calibration;         // --calibration FILE: the band chosen there
};

void run_evaluate(const EvalCli& c) {
  const ModelDims dims = model_dims(c.model);
  set_detector_threads(c.threads);
  const CollisionDetectorNet net = CollisionDetectorNet::load(c.detector, dims.latent_dim, dims.z0);
  check_detector_model(net, c.detector, c.model);
  const LabelledSamples s = samples_for(c.data, dims);
  if (!c.all && net.ensemble_size() > 1)
    throw InvalidArgument(c.detector + ": an ensemble of " + std::to_string(net.ensemble_size()) +
                          " detectors has no held-out split of its own (its members may have "
                          "trained on any sample); use --all on an independent test set");
  if (!c.all && s.size() != net.trained_samples())
    throw InvalidArgument(c.data + ": " + std::to_string(s.size()) + " samples, the detector was "
                          "trained on " + std::to_string(net.trained_samples()) +
                          " (its validation split does not apply; use --all)");
  if (!c.all && net.validation_indices().empty())
    throw InvalidArgument(c.detector + ": trained on every sample (--train-fraction 1), it has no validation "
                          "split; use --all on an independent test set");
  EvaluateOptions opt = c.eval;
  if (!c.defer_band.empty()) opt.defer_band = std::array<double, 2>{c.defer_band[0], c.defer_band[1]};
  std::optional<CalibratedBand> cal;
  if (!c.calibration.empty()) {
    if (!c.defer_band.empty())
      throw InvalidArgument("evaluate: --calibration and --defer-band both give the band; pass one");
    cal = calibrated_band(net, c.calibration, dims, c.eval);
    opt.defer_band = std::array<double, 2>{cal->lo, cal->hi};
  }
  const auto t0 = std::chrono::steady_clock::now();
  const DetectorEvaluation ev = c.all ? evaluate(net, s, opt) : evaluate(net, s, net.validation_indices(), opt);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::ordered_json js = evaluation_json(net, ev, c.all ? "all" : "validation");
  if (ev.defer_applied) {
    const DeferralOutcome& a = *ev.defer_applied;
    js["defer_applied"] = {{"lo", a.lo},  // an infinite end is written as null
                           {"hi", a.hi},
                           {"deferred", a.deferred},
                           {"share", a.share},
                           {"classify", a.classify},
                           {"fp_rate", a.fp_rate},
                           {"fn_rate", a.fn_rate}};
  }
  if (cal)
    js["calibration"] = {{"file", c.calibration},
                         {"samples", cal->samples},
                         {"lo", cal->lo},  // an infinite end is written as null
                         {"hi", cal->hi},
                         {"share", cal->share}};
  js["seconds"] = seconds;
  if (c.json) {
    std::printf("%s\n", js.dump().c_str());
  } else {
    // Rates of an empty class (no free or no colliding code), an AUC of one class, a
    // median of no misses are not numbers: printed as n/a (the JSON has null).
    auto pct = [](double v, int digits = 2) { return percent_text(v, digits); };
    auto num = [](double v, int digits = 4) {
      if (std::isnan(v)) return std::string("n/a");
      if (std::isinf(v)) return std::string(v > 0 ? "inf" : "-inf");
      char b[32];
      std::snprintf(b, sizeof b, "%.*g", digits, v);
      return std::string(b);
    };
    std::printf("%s on %s (%s, %lld samples): classify %s, fp %s, fn %s, colliding %s\n",
                c.detector.c_str(), c.data.c_str(), c.all ? "all" : "validation",
                (long long)ev.samples, pct(ev.classify).c_str(), pct(ev.fp_rate).c_str(),
                pct(ev.fn_rate).c_str(), pct(ev.collision_share, 1).c_str());
    std::printf("  confusion [[tn, fp], [fn, tp]] = [[%lld, %lld], [%lld, %lld]]\n",
                (long long)ev.confusion[0][0], (long long)ev.confusion[0][1],
                (long long)ev.confusion[1][0], (long long)ev.confusion[1][1]);
    std::printf("  rank %s (%s of %lld pairs ordered), mse %s (normalised %s)\n", num(ev.rank).c_str(),
                pct(ev.rank_accuracy, 1).c_str(), (long long)ev.rank_pairs, num(ev.mse).c_str(),
                num(ev.mse_norm).c_str());
    std::printf("  threshold %s; AUC %s; fn <= %.1f%% at threshold %s: fp %s, classify %s\n",
                num(ev.threshold, 3).c_str(), num(ev.auc).c_str(), 100 * ev.fn_target,
                num(ev.fn_target_threshold).c_str(), pct(ev.fn_target_fp_rate).c_str(),
                pct(ev.fn_target_classify).c_str());
    const std::string bound = ev.defer_confidence > 0
                                  ? " (Wilson upper bounds at " + std::to_string(int(std::lround(100 * ev.defer_confidence))) + "%)"
                                  : "";
    std::printf("  deferral for classify >= %.1f%% and fn <= %.1f%%%s: %s of the codes to the exact "
                "detector (band [%s, %s)), then classify %s, fp %s, fn %s\n",
                100 * ev.defer_accuracy, 100 * ev.fn_target, bound.c_str(), pct(ev.defer_share).c_str(),
                num(ev.defer_lo).c_str(), num(ev.defer_hi).c_str(), pct(ev.defer_classify).c_str(),
                pct(ev.defer_fp_rate).c_str(), pct(ev.defer_fn_rate).c_str());
    if (!ev.misses.bins.empty()) {
      std::printf("  fn rate by energy quartile of the colliding codes (low to high):");
      for (const EnergyBin& b : ev.misses.bins) std::printf(" %s", pct(b.fn_rate).c_str());
      std::printf("; depth norm sqrt(energy) median %s, of the misses median %s / max %s mesh units; "
                  "%s of the misses have one colliding pair\n",
                  num(ev.misses.depth_median).c_str(), num(ev.misses.missed_depth_median).c_str(),
                  num(ev.misses.missed_depth_max).c_str(), pct(ev.misses.missed_single_pair, 1).c_str());
    }
    if (ev.contact_types) {
      const ContactTypeStats& ct = *ev.contact_types;
      // A rate without cases (no type predicted: precision) reads n/a, as its JSON is null.
      std::printf("  contact types (%d regions, %zu types, %lld occur): recall %s, precision %s over "
                  "(sample, type); the exact set of types for %s of the codes (%s of those with any)\n",
                  ct.regions, ct.positives.size(), (long long)ct.types_present, pct(ct.recall).c_str(),
                  pct(ct.precision).c_str(), pct(ct.exact_sets).c_str(), pct(ct.exact_sets_colliding).c_str());
      const std::string worst = worst_contact_types(ct, 5);
      if (!worst.empty()) std::printf("  most missed types (regions a, b): %s\n", worst.c_str());
    }
    if (cal)
      std::printf("  calibration %s (%lld samples): band [%.9g, %.9g) defers %.2f%% of them\n",
                  c.calibration.c_str(), (long long)cal->samples, cal->lo, cal->hi, 100 * cal->share);
    if (ev.defer_applied) {
      const DeferralOutcome& a = *ev.defer_applied;
      std::printf("  given band [%.4g, %.4g): %s of the codes to the exact detector, then classify "
                  "%s, fp %s, fn %s\n",
                  a.lo, a.hi, pct(a.share).c_str(), pct(a.classify).c_str(), pct(a.fp_rate).c_str(),
                  pct(a.fn_rate).c_str());
    }
  }
}

}  // namespace

struct EnsembleCli {
  std::string model, out;
  std::vector<std::string> detectors;
  bool json = false;
};

void run_ensemble(const EnsembleCli& c) {
  const ModelDims dims = model_dims(c.model);
  check_output_file(c.out, "--out", c.detectors, kTorchMagic, "a detector file");
  const OutputLock out_lock = lock_output_file(c.out);
  for (size_t i = 0; i < c.detectors.size(); ++i)
    for (size_t j = 0; j < i; ++j) {
      std::error_code ec;
      if (c.detectors[i] == c.detectors[j] || fs::equivalent(c.detectors[i], c.detectors[j], ec))
        throw InvalidArgument("ensemble: " + c.detectors[i] + " is given twice (a member would count double)");
    }
  std::vector<CollisionDetectorNet> nets;
  for (const std::string& f : c.detectors) {
    nets.push_back(CollisionDetectorNet::load(f, dims.latent_dim, dims.z0));
    check_detector_model(nets.back(), f, c.model);
    // Members recorded under the legacy fingerprint join under the current one.
    if (!nets.back().model_fingerprint().empty()) nets.back().set_model_fingerprint(dims.fingerprint.current);
  }
  const CollisionDetectorNet e = CollisionDetectorNet::ensemble(std::move(nets));
  e.save(c.out);
  if (c.json) {
    nlohmann::ordered_json js = {{"detector", c.out},
                                 {"members", e.ensemble_size()},
                                 {"inputs", c.detectors},
                                 {"flops_per_sample", e.flops_per_sample()}};
    std::printf("%s\n", js.dump().c_str());
  } else {
    std::printf("wrote %s: an ensemble of %d detectors, %lld FLOPs per sample\n", c.out.c_str(),
                e.ensemble_size(), (long long)e.flops_per_sample());
  }
}

void register_detector(CLI::App& app) {
  auto t = std::make_shared<TrainCli>();
  CLI::App* train = app.add_subcommand(
      "train-detector",
      "Stage 2: train the learned collision detector on labelled samples (resumable: an "
      "interrupted run continues from DETECTOR.checkpoint)");
  train->add_option("--model", t->model, "model folder from train-embedding")->required();
  train->add_option("--data", t->data, "labelled samples (.h5) from augment/merge")->required();
  train->add_option("--variant", t->variant, "ours | entropy+pd | entropy+rank | entropy | nd")
      ->capture_default_str();
  train->add_option("--out", t->out, "detector file to write")->required();
  train->add_option("--epochs", t->det.epochs, "epochs")->capture_default_str()->check(cli::non_negative_integer());
  train->add_option("--batch", t->det.batch, "batch size")->capture_default_str()->check(cli::positive_integer());
  train->add_option("--lr", t->det.lr, "Adam learning rate")->capture_default_str()->check(learning_rate());
  train->add_option("--train-fraction", t->det.train_fraction,
                    "share of the samples trained on (the rest: validation)")->capture_default_str()
      ->check(positive_share());
  train->add_option("--seed", t->det.seed, "random seed (weights, split, batches)")->capture_default_str()->check(cli::seed_value());
  train->add_option("--activation", t->activation, "relu | silu | softplus")->capture_default_str();
  train->add_flag("--total-abs", t->det.total_abs,
                  "|Ssum - PDe_sum| in L_PD as the paper writes it (default: squared)");
  train->add_option("--threads", t->det.threads, "libtorch threads (results reproducible per count)")
      ->capture_default_str()
      ->check(cli::positive_integer(1024));
  add_architecture_options(train, t->arch);
  add_schedule_options(train, t->det);
  train->add_option("--init", t->det.init,
                    "warm start: a detector of the same architecture to start from (its weights "
                    "and normalisation)");
  train->add_option("--teacher", t->det.teacher,
                    "distillation: a detector whose probabilities soften the classifier's labels");
  train->add_option("--distill", t->det.distill,
                    "weight of the teacher's soft targets, 0..1 (target = (1-w) y + w p_teacher)")
      ->capture_default_str()
      ->check(cli::number_range(0, 1));
  add_clearance_option(train, t->det);
  add_contact_option(train, t->det);
  add_pd_target_option(train, t->det);
  train->add_option("--transfer", t->transfer,
                    "N unlabelled codes of the model's box (seed --transfer-seed) fitted to the teacher's "
                    "outputs beside the labels (needs --teacher; not exact labels)")
      ->check(cli::non_negative_number());
  train->add_option("--transfer-seed", t->transfer_seed,
                    "seed of the transfer codes (use one the labels never used)")
      ->capture_default_str()
      ->check(cli::seed_value());
  add_pretrain_options(train, t->pretrain, t->det);
  train->add_flag("--json", t->json, "print the report as JSON");
  train->callback([t, train] {
    t->distill_given = train->count("--distill") > 0;
    run_train(*t);
  });

  auto e = std::make_shared<EvalCli>();
  CLI::App* ev = app.add_subcommand(
      "evaluate", "evaluate a detector on labelled samples (its validation split by default)");
  ev->add_option("--model", e->model, "model folder from train-embedding")->required();
  ev->add_option("--detector", e->detector, "detector file from train-detector")->required();
  ev->add_option("--data", e->data, "labelled samples (.h5)")->required();
  ev->add_flag("--all", e->all, "every sample instead of the validation split");
  ev->add_option("--threads", e->threads, "libtorch threads")->capture_default_str()->check(cli::positive_integer(1024));
  ev->add_option("--threshold", e->eval.threshold, "call a code colliding when P >= this (0..1)")
      ->capture_default_str()
      ->check(cli::number_range(0.0, 1.0));
  ev->add_option("--fn-target", e->eval.fn_target,
                 "also report the operating point missing at most this share of collisions")
      ->capture_default_str()
      ->check(cli::number_range(0.0, 1.0));
  ev->add_option("--defer-accuracy", e->eval.defer_accuracy,
                 "also report the smallest share of codes to hand to the exact detector (a "
                 "probability band) for this combined accuracy and the --fn-target fn rate")
      ->capture_default_str()
      ->check(cli::number_range(0.0, 1.0));
  ev->add_option("--defer-confidence", e->eval.defer_confidence,
                 "C, 0 or in [0.5, 1): choose that band so that the Wilson upper bounds at level C of its "
                 "error and fn rates meet the targets (a margin for a band chosen on a calibration "
                 "set and applied elsewhere; 0: the targets on these samples)")
      ->capture_default_str()
      ->check(cli::number_range(0, 1));
  ev->add_option("--defer-band", e->defer_band,
                 "LO HI: also apply this deferral band (chosen elsewhere, e.g. by evaluate on the "
                 "detector's validation split) to these samples: codes with LO <= P < HI go to the "
                 "exact detector (inf allowed)")
      ->expected(2);
  ev->add_option("--calibration", e->calibration,
                 "FILE.h5: choose the deferral band on every sample of this file (for "
                 "--defer-accuracy and --fn-target; e.g. active's DETECTOR.calibration.h5 or a "
                 "uniform augment file used nowhere else) and apply it to --data");
  ev->add_flag("--json", e->json, "print one JSON object");
  ev->callback([e] { run_evaluate(*e); });

  auto en = std::make_shared<EnsembleCli>();
  CLI::App* ens = app.add_subcommand(
      "ensemble",
      "combine detectors of one model into one detector file: the mean logit (and energies) of "
      "its members, for evaluate, bench-detect, resolve and as a teacher");
  ens->add_option("--model", en->model, "model folder the detectors were trained for")->required();
  ens->add_option("--out", en->out, "ensemble detector file to write")->required();
  ens->add_option("detectors", en->detectors, "two or more detector files (ensembles are flattened)")
      ->required()
      ->expected(2, -1);
  ens->add_flag("--json", en->json, "print one JSON object");
  ens->callback([en] { run_ensemble(*en); });
}

}  // namespace lcol::cli
