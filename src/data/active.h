// Active learning of the collision boundary (`lcollision active`, issue 7).
//
// A run labels exactly `budget` codes with the exact detector (label_codes, the labels of
// augment) and trains one detector on them in rounds:
//   round 0: `initial` codes uniform in the 1.2x box (codes 0..initial-1 of the box for `seed`,
//            i.e. what `augment --seed seed --samples initial` labels), or the rows of
//            `start_data`; train from fresh weights (det.epochs epochs);
//   round r = 1..rounds: draw `candidates` codes uniform in the box (their own seed per round,
//            never `seed` itself), score them with the previous round's detector, label the
//            n_r most informative (n_r: the rest of the budget split evenly over the rounds),
//            append them to the run's samples file and retrain on everything labelled so far,
//            warm-started from the previous round (round_epochs epochs).
// Scores (lower = chosen first; ties by candidate index):
//   uncertainty: |p - 0.5| of the detector;
//   ensemble:    |mean p - 0.5| over the detector and ensemble - 1 members trained in the
//                round from it (warm start, half the epochs) with other seeds (other split and
//                batch order): uncertain or disagreeing members pull the mean towards 0.5;
//   boundary:    endpoints of collision-response rays: each candidate the detector calls
//                colliding is moved along the classifier's steepest descent to its first point
//                with p <= 0.5 (response/resolve.h gradient_ray_distance, kept in the box): the
//                points on the learned boundary that a response would return; candidates in
//                order, the uncertainty ranking fills up if too few collide.
//   uniform_share of each round's labels are candidates drawn at random instead (coverage).
// Calibration (calibration = N > 0): before round 0, N codes uniform in the box (seed
// calibration_seed(seed), never the run's seed nor a round's) are labelled exactly and held
// out: never trained on, never scored for selection. After each round the detector's
// deferral band (DetectorEvaluation: fewest codes to the exact detector for 97% accuracy and
// fn <= 2%) is chosen on them, and applied unchanged to the test set (test.defer_applied), so
// that a cascade of an actively trained detector (whose own validation split is the actively
// chosen codes, not the box's distribution) has a band that transfers. The N labels count
// against the budget: the rounds share budget - N.
// Every exact label counts: labels_used <= budget always, == budget when the run is complete
// (labels_used includes the calibration labels).
//
// Files (OUT = the detector path):
//   OUT                 the latest round's detector (after every round)
//   OUT.samples.h5      (or samples_out) every label of the run in label order, a "codes"
//                       samples file (data/samples.h): train-detector, evaluate --all, decode
//                       read it
//   OUT.calibration.h5  (calibration > 0) the held-out calibration labels, a "codes" samples
//                       file (evaluate --all reads it)
//   OUT.active.json     the run's state and per-round summaries (written atomically)
//   OUT.round<r>.pt     the detector of the last finished round (the next round starts from it)
//   OUT.checkpoint      training checkpoint of the round in progress
// Resumption: rerunning with the same arguments continues after the last finished round;
// labels of an interrupted round that are already in the samples file are reused (their codes
// are checked), its training resumes from the checkpoint. The result equals an uninterrupted
// run's (same thread counts). Other arguments: InvalidArgument (remove the state to restart).
#pragma once
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "nn/detector.h"

namespace lcol {

struct ActiveRound;

struct ActiveOptions {
  std::int64_t budget = 0;           // B: exact labels in all (> 0)
  int rounds = 0;                    // R rounds after the initial set (>= 0)
  std::uint64_t seed = 0;
  std::int64_t initial = 0;          // N0 uniform labels of round 0 (0: budget / (rounds + 1))
  std::string start_data;            // a samples file as round 0 instead (its rows count)
  std::int64_t candidates = 0;       // per round (0: 20 x that round's labels)
  std::string strategy = "uncertainty";  // uncertainty | ensemble | boundary
  int ensemble = 3;                  // members, strategy ensemble (>= 2)
  double uniform_share = 0;          // 0..1: share of a round's labels drawn at random
  std::int64_t calibration = 0;      // N held-out uniform labels for the deferral band (0: none;
                                     // 0 <= N < budget, counted in it)
  double defer_confidence = 0;       // the calibration band's confidence level (evaluate
                                     // --defer-confidence; DetectorEvaluation::defer_confidence)
  DetectorNetOptions det;            // architecture and training; det.epochs: round 0
  // Regions of the contact types (collision/contacts.h) every label carries when the detector
  // has the contact head (det.w_contact > 0; a start set must have the same); unused otherwise.
  int contact_regions = 32;
  int round_epochs = -1;             // epochs of rounds >= 1 (-1: det.epochs)
  // Pretraining of round 0's trunk on unlabelled codes (data/samples.h; regions 0: the
  // contact regions with the contact head, else 32; det.pretrain_epochs / pretrain_batch).
  // Not exact labels: they do not count in the budget. The later rounds warm-start from it.
  PretrainingSet pretrain;
  std::string test_data;             // optional uniform test file, evaluated after each round
  std::string samples_out;           // default OUT.samples.h5
  int threads = 1;                   // labelling workers (training: det.threads)
  std::int64_t block = 256;          // labels per committed block
  // Called from labelling workers after each label, and after each pretraining code's targets
  // (thread-safe use only).
  std::function<void()> on_label;
  // Called on the calling thread: the round and stage starting ("label", "train") with its
  // total (labels, epochs), and after each epoch.
  std::function<void(int round, const std::string& stage, std::int64_t total)> on_stage;
  std::function<void(const DetectorProgress&)> on_epoch;
  // Called on the calling thread for every round in order: the rounds of a resumed run as
  // soon as its state is read, then each computed round once it is committed (so a log
  // shows a long run's progress round by round).
  std::function<void(const ActiveRound&)> on_round;
};

struct ActiveRound {
  int round = 0;                    // 0: the initial set
  std::int64_t labels = 0;          // exact labels of this round
  std::int64_t labels_used = 0;     // of the run so far
  std::int64_t candidates = 0;      // scored (0 for round 0)
  std::int64_t reused = 0;          // labels found in the samples file (resumed round)
  double chosen_uncertainty = 0;    // mean |p - 0.5| of the chosen codes (previous detector;
                                    // ensemble: the members' mean p)
  double candidate_uncertainty = 0; // mean |p - 0.5| over all candidates
  double chosen_accuracy = 0;       // previous detector's accuracy on the chosen codes
  double colliding_share = 0;       // of this round's labels
  double validation_classify = 0;   // on the detector's own validation split (NaN: none, train_fraction 1)
  bool tested = false;              // test_data given:
  DetectorEvaluation test;          //   evaluation on every sample of it (with calibration:
                                    //   test.defer_applied is the calibration band's outcome)
  bool calibrated = false;          // calibration > 0:
  DetectorEvaluation calibration;   //   evaluation on every calibration sample; its defer_lo /
                                    //   defer_hi are the band to use (evaluate --defer-band)
  double select_seconds = 0, label_seconds = 0, train_seconds = 0, seconds = 0;
  double total_seconds = 0;         // wall time of the run so far (all sessions)
};

struct ActiveSummary {
  std::vector<ActiveRound> rounds;  // every finished round, resumed ones included
  std::int64_t labels_used = 0, budget = 0;
  int rounds_run = 0;               // rounds computed by this call
  bool complete = false;
  std::string detector, samples, state;
  std::string calibration;          // the calibration samples file ("" without calibration)
};

// Throws InvalidArgument on bad options or a state/samples file from other arguments,
// IoError/ParseError for missing or damaged inputs. An exception from a callback stops the
// run (as an interruption would) and propagates.
ActiveSummary active_learning(const std::string& model_dir, const std::string& out,
                              const ActiveOptions& options);

// A round as the JSON object the state file records for it (one line, no newline).
std::string active_round_json(const ActiveRound& round);

// Rounds' label counts: [N0, n_1, ..., n_R] summing to the budget.
std::vector<std::int64_t> active_schedule(std::int64_t budget, int rounds, std::int64_t initial);

// The seed of a run's calibration codes (distinct from `seed` and from every round's
// candidate seed; the codes are LatentBox::sample(calibration_seed(seed), 0, N)).
std::uint64_t calibration_seed(std::uint64_t seed);

}  // namespace lcol
