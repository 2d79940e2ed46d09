// lcollision active: active learning of the collision boundary (src/data/active.h).
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>

#include "cli_checks.h"
#include "commands.h"
#include "data/active.h"
#include "cli_io.h"
#include "detector_cli.h"
#include "mesh/errors.h"
#include "progress.h"

namespace lcol::cli {
namespace {

struct ActiveCli {
  std::string model, out, variant = "ours", activation = "relu";
  long long budget = 0, initial = 0, candidates = 0, block = 256, calibration = 0;
  int rounds = 0;
  unsigned long long seed = 0;
  ActiveOptions o;
  ArchitectureCli arch;
  bool json = false;
};

// The state file's record of the round, with the run's budget beside it.
nlohmann::json round_line(const ActiveRound& r, std::int64_t budget) {
  nlohmann::json js = nlohmann::json::parse(active_round_json(r));
  js["budget"] = budget;
  return js;
}

void run_active(ActiveCli& c) {
  ActiveOptions o = c.o;
  o.budget = c.budget;
  o.rounds = c.rounds;
  o.seed = c.seed;
  o.initial = c.initial;
  o.candidates = c.candidates;
  o.block = c.block;
  o.calibration = c.calibration;
  o.det.variant = parse_detector_variant(c.variant);
  o.det.activation = parse_activation(c.activation);
  apply_architecture(c.arch, o.det);
  // One progress line per stage of a round (on a terminal only).
  std::unique_ptr<Progress> progress;
  std::unique_ptr<ProgressTicker> ticker;
  auto end_stage = [&] {
    ticker.reset();
    if (progress) progress->finish();
    progress.reset();
  };
  o.on_stage = [&](int round, const std::string& stage, std::int64_t total) {
    end_stage();
    const std::string what = "active round " + std::to_string(round) + "/" + std::to_string(c.rounds) + " " + stage;
    const bool labels = stage == "label" || stage == "calibration", codes = stage == "pretraining targets";
    progress = std::make_unique<Progress>(what, (long long)total,
                                          labels ? "labels" : codes ? "codes" : stage == "train" ? "epochs" : "members");
    if (codes) ticker = std::make_unique<ProgressTicker>(*progress);
    if (labels) ticker = std::make_unique<ProgressTicker>(*progress);
  };
  o.on_label = [&] {
    if (progress) progress->add();
  };
  o.on_epoch = [&](const DetectorProgress&) {
    if (progress) {
      progress->add();
      progress->draw();
    }
  };
  // --json: a line per round as soon as it is known (resumed rounds first), for logs.
  if (c.json)
    o.on_round = [&](const ActiveRound& r) {
      end_stage();
      std::printf("%s\n", round_line(r, c.budget).dump().c_str());
      std::fflush(stdout);
    };
  {
    const ModelDims dims = model_dims(c.model);
    check_output_file(c.out, "--out", {o.start_data, o.test_data}, kTorchMagic, "a detector file");
    check_detector_file_model(o.det.teacher, c.model, dims.latent_dim, dims.z0);
    check_detector_file_model(o.det.init, c.model, dims.latent_dim, dims.z0);
  }
  const OutputLock out_lock = lock_output_file(c.out);  // another run into the same --out is refused
  const ActiveSummary s = active_learning(c.model, c.out, o);
  end_stage();
  if (c.json) {
    const nlohmann::ordered_json js = {{"detector", s.detector},
                                       {"samples", s.samples},
                                       {"state", s.state},
                                       {"calibration", s.calibration.empty() ? nlohmann::json() : nlohmann::json(s.calibration)},
                                       {"labels_used", s.labels_used},
                                       {"budget", s.budget},
                                       {"rounds", s.rounds.size()},
                                       {"rounds_run", s.rounds_run},
                                       {"complete", s.complete},
                                       {"seconds", s.rounds.empty() ? 0.0 : s.rounds.back().total_seconds}};
    std::printf("%s\n", js.dump().c_str());
    return;
  }
  for (const ActiveRound& r : s.rounds) {
    std::printf("round %d: %lld labels (%lld/%lld used)", r.round, (long long)r.labels,
                (long long)r.labels_used, (long long)s.budget);
    if (r.round > 0)
      std::printf(", chosen |p-0.5| %.3f vs %.3f over %lld candidates, previous detector right on %.1f%%",
                  r.chosen_uncertainty, r.candidate_uncertainty, (long long)r.candidates,
                  100 * r.chosen_accuracy);
    if (std::isnan(r.validation_classify))
      std::printf(", %.1f%% colliding, no validation split", 100 * r.colliding_share);
    else
      std::printf(", %.1f%% colliding, validation %.2f%%", 100 * r.colliding_share, 100 * r.validation_classify);
    if (r.tested)
      std::printf(", test %s (fp %s, fn %s)", percent_text(r.test.classify).c_str(),
                  percent_text(r.test.fp_rate).c_str(), percent_text(r.test.fn_rate).c_str());
    std::printf(", %.1f s\n", r.seconds);
    if (r.calibrated) {
      // The band to pass to evaluate / bench-detect --defer-band (float probabilities: 9 digits
      // round-trip).
      std::printf("  calibration band [%.9g, %.9g): %.2f%% of its %lld codes to the exact detector",
                  r.calibration.defer_lo, r.calibration.defer_hi, 100 * r.calibration.defer_share,
                  (long long)r.calibration.samples);
      if (r.tested && r.test.defer_applied)
        std::printf("; on the test set %s deferred, classify %s, fp %s, fn %s",
                    percent_text(r.test.defer_applied->share).c_str(),
                    percent_text(r.test.defer_applied->classify).c_str(),
                    percent_text(r.test.defer_applied->fp_rate).c_str(),
                    percent_text(r.test.defer_applied->fn_rate).c_str());
      std::printf("\n");
    }
  }
  std::printf("%s: %lld of %lld labels used, round 0 and %zu rounds after it (%d run now); labels in %s\n",
              s.detector.c_str(), (long long)s.labels_used, (long long)s.budget,
              s.rounds.empty() ? size_t(0) : s.rounds.size() - 1, s.rounds_run, s.samples.c_str());
}

}  // namespace

void register_active(CLI::App& app) {
  auto c = std::make_shared<ActiveCli>();
  CLI::App* cmd = app.add_subcommand(
      "active",
      "Active learning of the collision boundary: a uniform initial set, then rounds that label "
      "exactly only the candidate codes the current detector is least sure of, and retrain "
      "(warm start). Every exact label counts against --budget. Resumable: rerun the same "
      "command to continue after the last finished round (state in DETECTOR.active.json).");
  cmd->add_option("--model", c->model, "model folder from train-embedding")->required();
  cmd->add_option("--budget", c->budget, "B: exact labels in all")->required()->check(cli::positive_number());
  cmd->add_option("--rounds", c->rounds, "R: rounds after the initial set")->required()
      ->check(cli::non_negative_number());
  cmd->add_option("--seed", c->seed, "seed of the initial set (= augment --seed) and the candidates")->required()->check(cli::seed_value());
  cmd->add_option("--out", c->out, "detector file to write (the latest round's)")->required();
  cmd->add_option("--data", c->o.start_data, "initial labelled set (.h5) instead of a uniform one; its rows count");
  cmd->add_option("--initial", c->initial, "N0: uniform labels of round 0 (default B / (R + 1))")
      ->check(cli::non_negative_number());
  cmd->add_option("--candidates", c->candidates, "codes scored per round (default 20 x the round's labels)")
      ->check(cli::non_negative_number());
  cmd->add_option("--strategy", c->o.strategy,
                  "uncertainty (|p - 0.5|) | ensemble (and disagreement of --ensemble members) | "
                  "boundary (endpoints of response rays of candidates called colliding)")
      ->capture_default_str();
  cmd->add_option("--ensemble", c->o.ensemble, "members for --strategy ensemble (at least 2)")
      ->capture_default_str()
      ->check(cli::integer_from_to(2, 1024));
  cmd->add_option("--uniform-share", c->o.uniform_share, "share of each round's labels drawn at random")
      ->capture_default_str()
      ->check(cli::number_range(0, 1));
  cmd->add_option("--calibration", c->calibration,
                  "N uniform labels held out (counted in --budget) to choose each round's deferral band "
                  "(DETECTOR.calibration.h5); the band is applied to --test")
      ->check(cli::non_negative_number());
  cmd->add_option("--defer-confidence", c->o.defer_confidence,
                  "C, 0 or in [0.5, 1): choose the calibration band so that the Wilson upper bounds at level C of "
                  "its error and fn rates meet 97% / 2% (evaluate --defer-confidence; 0: on the codes)")
      ->capture_default_str()
      ->check(cli::number_range(0, 1));
  cmd->add_option("--epochs", c->o.det.epochs, "epochs of round 0")->capture_default_str()->check(cli::non_negative_integer());
  cmd->add_option("--round-epochs", c->o.round_epochs, "epochs of the warm-started rounds (default --epochs)")->check(cli::non_negative_integer());
  cmd->add_option("--test", c->o.test_data,
                  "uniform test set (.h5 from augment with a seed used nowhere else), evaluated after each round");
  cmd->add_option("--samples-out", c->o.samples_out, "samples file of the run's labels (default DETECTOR.samples.h5)");
  cmd->add_option("--variant", c->variant, "ours | entropy+pd | entropy+rank | entropy | nd")->capture_default_str();
  cmd->add_option("--activation", c->activation, "relu | silu | softplus")->capture_default_str();
  add_architecture_options(cmd, c->arch);
  add_schedule_options(cmd, c->o.det);
  add_clearance_option(cmd, c->o.det);
  add_contact_option(cmd, c->o.det);
  cmd->add_option("--contact-regions", c->o.contact_regions,
                  "R: geodesic regions of the model's reference for the contact types every label "
                  "carries (augment --contacts R; a --data start set must have the same); only used "
                  "with --contact-weight")
      ->check(cli::positive_number())
      ->capture_default_str();
  add_pd_target_option(cmd, c->o.det);
  add_pretrain_options(cmd, c->o.pretrain, c->o.det);
  cmd->add_option("--batch", c->o.det.batch, "batch size")->capture_default_str()->check(cli::positive_integer());
  cmd->add_option("--lr", c->o.det.lr, "Adam learning rate")->capture_default_str()->check(learning_rate());
  cmd->add_option("--train-fraction", c->o.det.train_fraction,
                  "share of the labels trained on (the rest: the detector's validation split)")
      ->capture_default_str()
      ->check(positive_share());
  cmd->add_option("--detector-seed", c->o.det.seed, "seed of the weights, split and batches")->capture_default_str()->check(cli::seed_value());
  cmd->add_option("--teacher", c->o.det.teacher, "distil every round from this detector's probabilities");
  cmd->add_option("--threads", c->o.threads, "labelling and training threads")->capture_default_str()->check(cli::positive_integer(1024));
  cmd->add_option("--block", c->block, "labels per committed block")->capture_default_str()->check(cli::positive_integer());
  cmd->add_flag("--json", c->json, "one JSON line per round, then a summary line");
  cmd->callback([c] {
    c->o.det.threads = std::max(1, c->o.threads);
    run_active(*c);
  });
}

}  // namespace lcol::cli
