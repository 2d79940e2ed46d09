// Detector architecture options shared by train-detector and active: --size full|compact and
// explicit layer widths (--cse-hidden 256,128 --cp-hidden 128,64 --classifier-hidden 32),
// which override the preset's.
#pragma once
#include <CLI/CLI.hpp>
#include <string>

#include "data/samples.h"
#include "mesh/errors.h"
#include "nn/detector.h"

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

// The optimisation beyond the paper's constant-rate Adam, shared by train-detector and active.
inline void add_schedule_options(CLI::App* cmd, DetectorNetOptions& o) {
  cmd->add_option("--lr-final", o.lr_final,
                  "cosine learning-rate schedule: the rate falls per step from --lr to --lr x this "
                  "(0..1; 1: constant, the paper's)")
      ->capture_default_str();
  cmd->add_option("--weight-decay", o.weight_decay,
                  "decoupled weight decay (AdamW); 0: plain Adam")
      ->capture_default_str();
}

// The clearance head (train-detector, active).
inline void add_clearance_option(CLI::App* cmd, DetectorNetOptions& o) {
  cmd->add_option("--clearance-weight", o.w_clear,
                  "clearance head: regress the samples' clearance (augment --clearance) beside the "
                  "energies with this loss weight, and let the classifier read it (0: the paper's network)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

inline std::string widths_string(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : ",") + std::to_string(x);
  return s;
}

// A detector trained on another model's codes (same sizes, other embedding) would answer
// silently for meaningless codes: refuse it when it records its model (detectors saved before
// the fingerprint was stored have none and are taken on trust).
inline void check_detector_model(const CollisionDetectorNet& net, const std::string& detector_path,
                                 const std::string& model_dir) {
  if (net.model_fingerprint().empty()) return;
  const std::string f = model_fingerprint(model_dir);
  if (net.model_fingerprint() != f)
    throw InvalidArgument(detector_path + ": trained for another model (fingerprint " +
                          net.model_fingerprint() + ", " + model_dir + " has " + f + ")");
}

}  // namespace lcol::cli
