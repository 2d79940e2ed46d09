// Helpers of the detector commands: architecture options shared by train-detector and active
// (--size full|compact and explicit layer widths --cse-hidden 256,128 --cp-hidden 128,64
// --classifier-hidden 32, which override the preset's), the model's sizes and checked samples
// files, and the deferral band of a calibration file.
#pragma once
#include <CLI/CLI.hpp>
#include <cfloat>
#include <array>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "cli_checks.h"
#include "mesh/json_file.h"
#include "data/samples.h"
#include "mesh/errors.h"
#include "nn/detector.h"
#include "nn/pose_space.h"

namespace lcol::cli {

struct ArchitectureCli {
  std::string size = "full", cse, cp, classifier;
};

inline void add_architecture_options(CLI::App* cmd, ArchitectureCli& a) {
  cmd->add_option("--size", a.size,
                  "layer widths preset: full (the paper's: CSE 512,256,256, CP 512,256,256,128, "
                  "classifier 64,64) | compact (CSE 256,128, CP 128,64, classifier 32)")
      ->capture_default_str();
  cmd->add_option("--cse-hidden", a.cse, "collision state encoder widths, e.g. 256,128 (last = S0)");
  cmd->add_option("--cp-hidden", a.cp, "hidden widths of each collision predictor, e.g. 128,64");
  cmd->add_option("--classifier-hidden", a.classifier, "hidden widths of the classifier, e.g. 32");
}

inline void apply_architecture(const ArchitectureCli& a, DetectorNetOptions& o) {
  apply_detector_size(a.size, o);
  if (!a.cse.empty()) o.cse_hidden = parse_widths(a.cse);
  if (!a.cp.empty()) o.cp_hidden = parse_widths(a.cp);
  if (!a.classifier.empty()) o.classifier_hidden = parse_widths(a.classifier);
}

// Learning rates and shares of the labels (train-detector, active): lr up to 1e30 (beyond it
// libtorch's float conversion fails), shares in (0, 1].
inline CLI::Validator learning_rate() { return cli::number_in(1e-30, 1e30, "a learning rate in (0, 1e30]", "POSITIVE"); }
inline CLI::Validator positive_share() { return cli::number_in(DBL_TRUE_MIN, 1, "a share in (0, 1]", "(0 - 1]"); }

// The optimisation beyond the paper's constant-rate Adam, shared by train-detector and active.
inline void add_schedule_options(CLI::App* cmd, DetectorNetOptions& o) {
  cmd->add_option("--lr-final", o.lr_final,
                  "cosine learning-rate schedule: the rate falls per step from --lr to --lr x this "
                  "(0..1; 1: constant, the paper's)")
      ->capture_default_str()
      ->check(cli::number_range(0, 1));
  cmd->add_option("--weight-decay", o.weight_decay,
                  "decoupled weight decay (AdamW); 0: plain Adam")
      ->capture_default_str()
      ->check(cli::non_negative_number());
}

// The clearance head (train-detector, active).
inline void add_clearance_option(CLI::App* cmd, DetectorNetOptions& o) {
  cmd->add_option("--clearance-weight", o.w_clear,
                  "clearance head: regress the samples' clearance (augment --clearance) beside the "
                  "energies with this loss weight, and let the classifier read it (0: the paper's network)")
      ->check(cli::non_negative_number())
      ->capture_default_str();
}

// The contact head (train-detector, active).
inline void add_contact_option(CLI::App* cmd, DetectorNetOptions& o) {
  cmd->add_option("--contact-weight", o.w_contact,
                  "contact head: predict each contact type (which pair of body regions touches; "
                  "samples from augment --contacts R) with this loss weight, the collision probability "
                  "being their noisy OR (0: the paper's classifier)")
      ->check(cli::non_negative_number())
      ->capture_default_str();
}

// What L_PD regresses (train-detector, active): the paper's energies or depth norms (names as
// parse_pd_target reads them; a bad one is its InvalidArgument).
inline void add_pd_target_option(CLI::App* cmd, DetectorNetOptions& o) {
  cmd->add_option_function<std::string>(
         "--pd-target", [&o](const std::string& name) { o.pd_target = parse_pd_target(name); },
         "what the collision predictors regress: energy (the paper's: sum of PD^2 per domain) | "
         "depth (its square root per domain, linear across the contact boundary)")
      ->default_str("energy");
}

// Pretraining of the trunk on unlabelled codes (train-detector, active).
inline void add_pretrain_options(CLI::App* cmd, PretrainingSet& p, DetectorNetOptions& o) {
  cmd->add_option("--pretrain", p.codes,
                  "N unlabelled codes of the model's box (seed --pretrain-seed), decoded: the trunk is first "
                  "fitted to their region distances (no collision test; not exact labels)")
      ->check(cli::non_negative_number());
  cmd->add_option("--pretrain-seed", p.seed, "seed of the pretraining codes (use one the labels never used)")
      ->capture_default_str()
      ->check(cli::seed_value());
  cmd->add_option("--pretrain-epochs", o.pretrain_epochs, "pretraining epochs over the N codes")
      ->capture_default_str()
      ->check(cli::positive_number());
  cmd->add_option("--pretrain-batch", o.pretrain_batch, "pretraining batch size")
      ->capture_default_str()
      ->check(cli::positive_number());
  cmd->add_option("--pretrain-keys", p.keys,
                  "key vertices of the region distances (farthest-point sample of the reference)")
      ->capture_default_str()
      ->check(cli::number_range(2, 1 << 20));
  cmd->add_option("--pretrain-regions", p.regions,
                  "regions of the region distances (0: the contact regions, else 32)")
      ->capture_default_str()
      ->check(cli::non_negative_number());
}

inline std::string widths_string(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : ",") + std::to_string(x);
  return s;
}

// A detector trained on another model's codes (same sizes, other embedding) would answer
// silently for meaningless codes: refuse it when it records its model (detectors saved before
// the fingerprint was stored have none and are taken on trust).
// `known`: the model's fingerprints as read with it (PoseSpace::load(dir, fingerprint)); else
// they are read from the folder here.
inline void check_detector_model(const CollisionDetectorNet& net, const std::string& detector_path,
                                 const std::string& model_dir, const ModelFingerprint* known = nullptr) {
  if (net.model_fingerprint().empty()) return;
  const ModelFingerprint f = known ? *known : model_fingerprints(model_dir);
  if (!f.matches(net.model_fingerprint()))
    throw InvalidArgument(detector_path + ": trained for another model (fingerprint " +
                          net.model_fingerprint() + ", " + model_dir + " has " + f.current +
                          "; or that folder's files changed since)");
}

// A detector given as a warm start or a teacher must be of the model too (the same check as
// check_detector_model; an empty path is no detector).
inline void check_detector_file_model(const std::string& path, const std::string& model_dir, int latent_dim, int z0) {
  if (!path.empty()) check_detector_model(CollisionDetectorNet::load(path, latent_dim, z0), path, model_dir);
}

struct ModelDims {
  int latent_dim = 0, z0 = 0;
  std::string dir;  // the model folder
  ModelFingerprint fingerprint;  // its fingerprints (samples.h)
};

// latent_dim and z0 from MODEL_DIR/model.json (the detector needs nothing else of the model).
inline ModelDims model_dims(const std::string& model_dir) {
  const std::string path = model_dir + "/model.json";
  // model.json and the fingerprints are read together (read_model_consistently): a folder
  // rewritten in between would pair one model's sizes with another's fingerprint.
  ModelFingerprint fingerprint;
  ModelDims d = read_model_consistently(model_dir, fingerprint, [&] {
    const nlohmann::json js = read_model_json(model_dir);
    ModelDims m;
    try {
      m.latent_dim = js.at("latent_dim").get<int>();
      m.z0 = js.at("z0").get<int>();
    } catch (const nlohmann::json::exception&) {
      throw ParseError(path, 0, "expected integer fields latent_dim and z0");
    }
    if (m.z0 < 1 || m.latent_dim <= m.z0)
      throw ParseError(path, 0, "bad latent_dim/z0 " + std::to_string(m.latent_dim) + "/" +
                                    std::to_string(m.z0));
    return m;
  });
  d.dir = model_dir;
  d.fingerprint = fingerprint;
  return d;
}

// The same of a model loaded with its fingerprints (PoseSpace::load(dir, fingerprint)).
inline ModelDims model_dims(const PoseSpace& space, const std::string& model_dir, const ModelFingerprint& fingerprint) {
  ModelDims d;
  d.latent_dim = space.latent_dim();
  d.z0 = space.embedding().z0();
  d.dir = model_dir;
  d.fingerprint = fingerprint;
  return d;
}

inline LabelledSamples samples_for(const std::string& data, const ModelDims& d) {
  // Samples of another model (same sizes, other embedding) would train or evaluate silently
  // on meaningless codes.
  const SamplesInfo info = read_samples_info(data);
  if (!d.fingerprint.matches(info.model_fingerprint))
    throw InvalidArgument(data + ": labelled with another model (fingerprint " +
                          info.model_fingerprint + ", " + d.dir + " has " + d.fingerprint.current + ")");
  LabelledSamples s = read_samples(data);
  if (s.zall.cols() != d.latent_dim || s.domain_energy.cols() != d.z0)
    throw TopologyError(data + ": samples have latent_dim " + std::to_string(s.zall.cols()) +
                        " and z0 " + std::to_string(s.domain_energy.cols()) +
                        ", the model has " + std::to_string(d.latent_dim) + " and " +
                        std::to_string(d.z0));
  return s;
}

// The deferral band chosen on a calibration samples file (DetectorEvaluation's defer band on
// every sample of it, for the targets of `targets`): evaluate / bench-detect --calibration.
struct CalibratedBand {
  double lo = 0, hi = 0;     // [lo, hi), hi may be +infinity
  double share = 0;          // of the calibration samples deferred
  std::int64_t samples = 0;
};
inline CalibratedBand calibrated_band(const CollisionDetectorNet& net, const std::string& path,
                                      const ModelDims& dims, const EvaluateOptions& targets) {
  EvaluateOptions o = targets;
  o.defer_band.reset();
  const DetectorEvaluation e = evaluate(net, samples_for(path, dims), o);
  return CalibratedBand{e.defer_lo, e.defer_hi, e.defer_share, e.samples};
}

}  // namespace lcol::cli
