// Stage 2 of LCollision: the learned self-collision detector on latent codes Zall.
//
// Shapes (float32, row-major Eigen; one code = one contiguous row):
//   Zall: L = latent_dim() floats, Zall = (Z0 [K], Z_1 [D], ..., Z_K [D]), K = z0(),
//         D = (L - K) / K (the layout of nn/embedding.h).
//   Energies are in squared mesh units (PDe-sum of Algorithm 1); the networks regress them
//   in a normalised unit, raw / energy_scale(), where energy_scale() is the mean energy of
//   the colliding training samples (stored with the detector).
//   PdTarget::Depth (beyond the paper) regresses depth norms instead: t_k = sqrt(e_k) of the
//   domain energies e_k (mesh units) and E = sum_k t_k, in units of the mean E of the
//   colliding training samples (depth_scale()); energy_scale() is then its square. Such a
//   target grows linearly across the contact boundary, where sum PD^2 is flat. predict()
//   still returns energies (squared mesh units): e_k = max(S_k, 0)^2 and their sum.
//
// Networks (paper section 4.1):
//   CSE:  Zall (standardised per coordinate with the training mean/std) -> 512 -> 256 -> 256,
//         activation after each layer; S0 = the 256-wide last hidden layer (the paper does not
//         say whether S0 is that layer or a further projection; we take the layer itself).
//   CP_k: concat(S0, Z_k) -> 512 -> 256 -> 256 -> 128 -> S_k (linear scalar output), k = 1..K,
//         all K run as one batched product (weights [K, in, out]); Ssum = sum_k S_k.
//   Classifier: (S_1..S_K) -> 64 -> 64 -> logit; probability = sigmoid(logit).
//   Variant nd ("no decomposition"): CSE -> one linear scalar Ssum; classifier on Ssum.
//   Contact head (w_contact > 0, beyond the paper): a linear map S0 -> T logits l_t, one per
//   contact type of collision/contacts.h (R regions of the reference, T = R (R + 1) / 2,
//   R from the samples: augment --contacts R); it replaces the classifier: the collision
//   probability is their noisy OR, P = 1 - prod_t (1 - sigmoid(l_t)), as a logit
//   log(1 - F) - log F with log F = sum_t log sigmoid(-l_t), capped at -1e-6 (logit >= -13.8).
//   Each type is a simpler boundary (one pair of body parts) than their union, and every
//   exact label says which types it holds, not only whether one does. The CP heads and
//   L_PD / L_rank stay as in the variant.
//   Clearance head (w_clear > 0, beyond the paper): a linear map S0 -> c, the predicted
//   clearance of collision/clearance.h in units of its std over the training split; the
//   classifier then reads (S_1..S_K, c) (nd: (Ssum, c)). It gives the free side of the
//   boundary a target (penetration energies are all zero there).
//
// Losses (normalised energy units; t_k = domain_energy[k] / scale, E = energy / scale):
//   L_PD      = mean_batch [ sum_k (S_k - t_k)^2 + (Ssum - E)^2 ]   (squared total term by
//               default, see DetectorNetOptions::total_abs; nd: (Ssum - E)^2 only)
//   L_rank    = mean over random pairs (i, perm(i)) of the batch whose energies differ of
//               max(0, alpha - sign(E_j - E_i) (Ssum_j - Ssum_i)), alpha = mean |E_i - E_j|
//               over all pairs of training samples (normalised units; ties are skipped)
//   L_entropy = binary cross entropy of the classifier against `colliding`
//   L_clear   = mean_batch (c - clearance / clear_scale)^2 (with the head only)
//   L_contact = mean_batch sum_t BCE(l_t, type t present) (contact head only; weight
//               w_contact: each type's term weighs w_contact / w_entropy of the classifier's)
//   L = 5 L_PD + 2 L_rank + 2 L_entropy (+ w_clear L_clear + w_contact L_contact); the variants drop terms (see
//   DetectorVariant).
//
// Determinism: the same options (seed, thread count) on the same samples give bit-identical
// weights. Checkpoints are written atomically (PATH.tmp, then rename) after every
// checkpoint_every epochs and training resumes from them exactly.
#pragma once
#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "data/samples.h"
#include "nn/embedding.h"

namespace lcol {

enum class DetectorVariant {
  Ours,         // 5 L_PD + 2 L_rank + 2 L_entropy
  EntropyPD,    // 5 L_PD + 2 L_entropy
  EntropyRank,  // 2 L_rank + 2 L_entropy
  Entropy,      // 2 L_entropy
  ND,           // no decomposition: CSE -> Ssum; 5 (Ssum - E)^2 + 2 L_rank + 2 L_entropy
};
// "ours" | "entropy+pd" | "entropy+rank" | "entropy" | "nd"; InvalidArgument otherwise.
DetectorVariant parse_detector_variant(const std::string& name);
std::string to_string(DetectorVariant v);

enum class PdTarget {
  Energy,  // the paper's: S_k regress the domain energies (squared mesh units)
  Depth,   // S_k regress sqrt of the domain energies (mesh units), Ssum their sum
};
// "energy" | "depth"; InvalidArgument otherwise.
PdTarget parse_pd_target(const std::string& name);
std::string to_string(PdTarget t);

enum class Activation {
  ReLU,      // the paper's
  SiLU,      // smooth
  Softplus,  // smooth (twice differentiable: for the constrained optimiser of the response)
};
// "relu" | "silu" | "softplus"; InvalidArgument otherwise.
Activation parse_activation(const std::string& name);
std::string to_string(Activation a);

struct DetectorNetOptions {
  DetectorVariant variant = DetectorVariant::Ours;
  Activation activation = Activation::ReLU;
  std::vector<int> cse_hidden = {512, 256, 256};       // last = width of S0
  std::vector<int> cp_hidden = {512, 256, 256, 128};   // per collision predictor
  std::vector<int> classifier_hidden = {64, 64};
  int epochs = 30;
  int batch = 32;
  double lr = 1e-3;                // Adam (AdamW when weight_decay > 0)
  // Learning-rate schedule: lr_final < 1 anneals the rate per step along a half cosine from
  // lr at the first step to lr * lr_final after the last one (1: constant, the paper's).
  double lr_final = 1.0;           // 0..1
  // Decoupled weight decay (AdamW, per step: w -= lr_t * weight_decay * w); 0: plain Adam.
  double weight_decay = 0;         // >= 0
  double train_fraction = 0.7;     // the rest is the validation split
  double w_pd = 5, w_rank = 2, w_entropy = 2;
  bool total_abs = false;          // true: |Ssum - E| as the notes write it; false: squared
  // What L_PD and L_rank regress (see the header comment). Stored with the detector.
  PdTarget pd_target = PdTarget::Energy;
  // Clearance head and its loss weight (> 0 needs samples with clearance: augment
  // --clearance); 0: no head, the paper's network. Stored with the detector.
  double w_clear = 0;              // >= 0
  // Contact head and its loss weight (> 0 needs samples with contact types: augment
  // --contacts R); 0: no head. With the head the collision probability is the noisy OR of
  // the T = R (R + 1) / 2 contact-type probabilities (see the header comment). Stored with
  // the detector, as is R (taken from the samples).
  double w_contact = 0;            // >= 0
  std::uint64_t seed = 0;          // weights, split, batch order, rank pairs
  // libtorch intra-op threads (results reproducible per count); OpenBLAS stays at one thread;
  // n > 1 wants OMP_WAIT_POLICY=PASSIVE in the environment, see EmbeddingOptions::threads.
  int threads = 1;
  int checkpoint_every = 1;        // epochs
  // Warm start: a detector file training starts from instead of fresh weights: its weights
  // and its normalisation (code mean/std, energy scale, ranking margin) are kept, so before
  // the first step the network computes exactly the init's function. It must have this
  // architecture (variant, activation, widths; InvalidArgument otherwise) and these codes
  // (TopologyError for another latent_dim / z0). Empty: fresh weights from `seed`.
  std::string init;
  // Distillation: a detector file (any architecture, same codes) whose classifier
  // probabilities p_T soften the labels of L_entropy: target = (1 - distill) y + distill p_T.
  // Validation accuracy stays against the exact labels. Empty: hard labels only.
  std::string teacher;
  double distill = 1.0;            // 0..1, the weight of the teacher's soft targets
  // Transfer codes (needs a teacher): unlabelled codes (N x L, e.g. LatentBox::sample with a
  // seed the labels never used) whose only targets are the teacher's outputs, so a student
  // can match its teacher beyond the labelled codes. They are not exact labels. Every step
  // also fits `batch` of them (cycled in an order that depends on (seed, epoch) only) with
  //   w_entropy BCE(logit, p_T) + w_pd [ sum_k (S_k - S_k,T)^2 + (Ssum - Ssum_T)^2 ]
  // (the teacher's energies in the student's normalised unit; the per-domain term only when
  // both decompose, the PD terms only for variants with L_PD; no clearance term: the
  // teacher's clearance is not used). Null or 0 rows: none.
  std::shared_ptr<const MatrixXfR> transfer;
  // Pretraining on unlabelled codes (session 17): codes (N x L, e.g. LatentBox::sample with a
  // seed the labels never used) and per-code geometric targets (N x A, finite; e.g.
  // RegionDistances::targets of the decoded meshes, collision/region_distances.h). Before the
  // labelled epochs the trunk (the CSE layers) and a linear head [S0 -> A] are fitted to the
  // column-standardised targets for pretrain_epochs (mean squared error; columns constant
  // over the codes are left out; Adam/AdamW with lr and weight_decay, lr_final's cosine over
  // the pretraining steps, batch pretrain_batch, an order that depends on (seed, epoch) only);
  // then the head is dropped and the labelled training starts from that trunk. The targets are
  // not exact labels. progress() is called after every pretraining epoch too (pretraining =
  // true). A resumed run whose checkpoint has a labelled epoch skips the pretraining (its
  // weights are in the checkpoint); an interrupted pretraining is redone from the start.
  // Null or 0 rows: none. Not with init (a warm start has a trunk already).
  std::shared_ptr<const MatrixXfR> pretrain_codes, pretrain_targets;
  int pretrain_epochs = 10;        // >= 1
  int pretrain_batch = 256;        // >= 1
  // init, teacher, distill, transfer and the pretraining are not stored with the detector (nor
  // are threads and checkpoint_every); a checkpoint records the weights of init and teacher it
  // was made with and checksums of the transfer codes and of the pretraining set.
};

// Layer widths of the paper's network ("full": CSE 512-256-256, CP 512-256-256-128,
// classifier 64-64) and of a compact one ("compact": CSE 256-128, CP 128-64, classifier 32,
// about 13x fewer FLOPs at |Z0| = 10, |Zk| = 4). InvalidArgument for another name.
void apply_detector_size(const std::string& name, DetectorNetOptions& o);
// "256,128" -> {256, 128}; InvalidArgument unless a comma-separated list of positive integers
// (empty allowed only when allow_empty, for a classifier or predictor without hidden layers).
std::vector<int> parse_widths(const std::string& list, bool allow_empty = false);

struct DetectorProgress {
  // true for the pretraining epochs (DetectorNetOptions::pretrain_codes): epoch of
  // pretrain_epochs, loss = the epoch's mean squared error of the standardised targets.
  bool pretraining = false;
  int epoch = 0, epochs = 0;
  double loss = 0;                     // mean training loss of the epoch
  double pd = 0, rank = 0, entropy = 0;  // its unweighted terms
  double val_accuracy = 0;             // classifier accuracy on the validation split
};

struct DetectorPrediction {
  Eigen::VectorXf probability;   // M, P(colliding)
  Eigen::VectorXd energy;        // M, predicted PDe-sum (Ssum), raw units
  MatrixXfR domain_energy;       // M x K predicted S_k, raw units (M x 0 for nd)
  // M predicted clearances (mesh units) for one network with the clearance head; empty
  // otherwise (no head, or an ensemble).
  Eigen::VectorXd clearance;
  // M x T contact-type probabilities (collision/contacts.h: type t of the detector's R
  // regions) for one network with the contact head; empty otherwise.
  MatrixXfR contact_probability;
};

class CollisionDetectorNet {
 public:
  CollisionDetectorNet();
  ~CollisionDetectorNet();
  CollisionDetectorNet(CollisionDetectorNet&&) noexcept;
  CollisionDetectorNet& operator=(CollisionDetectorNet&&) noexcept;

  // Trains on `samples` (zall M x L, domain_energy M x z0, energy, colliding), L = z0 (1 + D).
  // Throws InvalidArgument on inconsistent shapes or options. `checkpoint` as in
  // BilevelEmbedding::train (empty: none; an existing checkpoint for other data or options
  // throws Error). `progress` is called after every epoch (after its checkpoint); an
  // exception from it stops training and propagates.
  static CollisionDetectorNet train(const LabelledSamples& samples, int z0,
                                    const DetectorNetOptions& options,
                                    const std::string& checkpoint = "",
                                    const std::function<void(const DetectorProgress&)>& progress = {});

  // P(colliding) of one code (L floats).
  float probability(const float* z) const;
  // Per row of Z (M x L).
  Eigen::VectorXf probabilities(const MatrixXfR& Z) const;
  DetectorPrediction predict(const MatrixXfR& Z) const;
  // P(colliding) of z and its gradient d P / d z (L floats, autograd through the networks).
  // With relu the gradient is piecewise constant in the hidden units; use silu/softplus
  // for second-order optimisers.
  double probability_and_gradient(const float* z, float* grad) const;
  // The classifier's logit (log-odds, before the sigmoid) of z and its gradient d logit / d z:
  // unlike the probability it does not saturate in float32 deep inside the colliding region
  // (the collision response constrains it).
  double logit_and_gradient(const float* z, float* grad) const;
  // The same for every row of Z (M x L) in one batched pass: returns the M logits and sets
  // G (M x L) to their gradients d logit_i / d z_i (rows are independent). Row i equals
  // logit_and_gradient of that row up to float rounding of the batched products.
  Eigen::VectorXf logits_and_gradients(const MatrixXfR& Z, MatrixXfR& G) const;

  // An ensemble: the mean logit of the detectors (and their mean energies) as one detector,
  // for detection, evaluation and response alike (its gradient is the mean gradient). They
  // must be for the same codes (latent_dim, z0: TopologyError), of one variant and model
  // (InvalidArgument); any architecture and training otherwise. Ensembles given are
  // flattened. options(), the splits, energy_scale() and rank_alpha() are the first's, so
  // evaluate an ensemble on an independent test set (`evaluate --all`), not on a split.
  // It saves and loads as one file (an older reader refuses it); it cannot be a warm start.
  static CollisionDetectorNet ensemble(std::vector<CollisionDetectorNet> detectors);
  int ensemble_size() const;  // 1 for a single network

  int latent_dim() const;  // L
  int z0() const;          // K
  // Floating-point operations of one code's forward pass: 2 x the multiply-adds of the dense
  // layers (biases and activations not counted), summed over an ensemble's members.
  std::int64_t flops_per_sample() const;
  DetectorVariant variant() const;
  Activation activation() const;
  const DetectorNetOptions& options() const;  // as trained (threads/checkpoint_every not stored)
  double energy_scale() const;  // raw energy per normalised unit (Depth: depth_scale()^2)
  // Depth targets: mesh units per normalised unit of S_k; energy targets: sqrt(energy_scale()).
  double depth_scale() const;
  PdTarget pd_target() const;
  double rank_alpha() const;    // the ranking margin, normalised units
  bool has_clearance_head() const;  // options().w_clear > 0 (the first network's for an ensemble)
  int contact_regions() const;      // R of the contact head; 0 without (the first network's)
  // The seeded split of the training samples (sorted indices into them), and their count.
  const std::vector<std::int64_t>& train_indices() const;
  const std::vector<std::int64_t>& validation_indices() const;
  std::int64_t trained_samples() const;

  // The fingerprint of the stage-1 model whose codes the detector was trained on (the
  // model_fingerprint of data/samples.h: 16 hex digits; empty for detectors saved before it was
  // recorded). Stored with the detector; train-detector and active set it, and the commands
  // that take --model and --detector refuse a detector of another model with it.
  const std::string& model_fingerprint() const;
  void set_model_fingerprint(const std::string& fingerprint);

  // One file with the options, normalisation, split and weights (PATH.tmp, then rename).
  void save(const std::string& path) const;
  // Throws IoError if unreadable, a folder or not a regular file (a FIFO is refused, never
  // waited on), ParseError if not a detector or damaged (every record is checked against its
  // CRC-32), TopologyError if it was trained for another latent_dim / z0 than expected (when > 0).
  static CollisionDetectorNet load(const std::string& path, int expected_latent_dim = 0,
                                   int expected_z0 = 0);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

// A given deferral band [lo, hi) applied to other samples: the cascade of DetectorEvaluation
// with a band chosen elsewhere (say on the detector's validation split, then reported on an
// independent test set, so that the band is not fitted to the figures it reports).
struct DeferralOutcome {
  double lo = 0, hi = 0;            // the band applied (hi may be +infinity)
  std::int64_t samples = 0;         // M
  std::int64_t deferred = 0;        // lo <= p < hi: decided by the exact detector (right)
  std::int64_t fp = 0, fn = 0;      // network answers that are wrong: free called colliding
                                    //   (p >= hi) / colliding called free (p < lo)
  std::int64_t colliding = 0;       // colliding samples
  double share = 0;                 // deferred / M
  double classify = 0;              // 1 - (fp + fn) / M
  double fp_rate = 0;               // fp / free samples (NaN when none)
  double fn_rate = 0;               // fn / colliding samples (NaN when none)
};

// How deep the collisions are that a classifier misses. The colliding samples, sorted by their
// exact energy (PDe-sum: the sum over colliding pairs of the squared penetration depth, squared
// mesh units), are cut into `bins` groups of (nearly) equal count, floor(b P / bins) ..
// floor((b + 1) P / bins) - 1 in that order (equal energies may fall in adjacent groups); each
// group's fn rate is the share of it with probability < threshold. Depth norms are
// sqrt(energy) in mesh units: for a pose whose deepest pair penetrates d and whose n pairs
// collide, d <= sqrt(energy) <= sqrt(n) d.
struct EnergyBin {
  double energy_lo = 0, energy_hi = 0;  // smallest and largest energy in the group
  std::int64_t colliding = 0, missed = 0;
  double fn_rate = 0;                   // missed / colliding
};
struct MissProfile {
  std::vector<EnergyBin> bins;      // ascending energy (empty when no sample collides)
  std::int64_t colliding = 0, missed = 0;
  double depth_median = NAN;        // median depth norm of the colliding samples
  double missed_depth_median = NAN; // of the false negatives (NaN when none)
  double missed_depth_max = NAN;
  double missed_single_pair = NAN;  // share of the false negatives with exactly one colliding pair
};
// InvalidArgument for sizes that differ, bins < 1, a negative or non-finite energy of a
// colliding sample. O(M log M).
MissProfile miss_profile(const Eigen::VectorXf& probability,
                         const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& colliding,
                         const Eigen::VectorXd& energy, const Eigen::VectorXi& pairs, double threshold,
                         int bins = 4);

// How well a contact head names each sample's contact types (collision/contacts.h: type t
// joins regions contact_type_pair(R, t)). Type t is predicted for a sample when its
// probability is >= the threshold. Counts are over the evaluated samples.
struct ContactTypeStats {
  int regions = 0;                      // R (T = R (R + 1) / 2 types)
  std::int64_t samples = 0;
  std::vector<std::int64_t> positives;  // T: samples that have type t
  std::vector<std::int64_t> predicted;  // T: samples with p_t >= threshold
  std::vector<std::int64_t> hits;       // T: samples that have it and are predicted to
  std::int64_t types_present = 0;       // types with at least one positive
  double recall = NAN;      // sum hits / sum positives over (sample, type) (NaN: no positive)
  double precision = NAN;   // sum hits / sum predicted (NaN: nothing predicted)
  double exact_sets = NAN;  // share of samples whose predicted type set is exactly their own
  double exact_sets_colliding = NAN;  // the same among samples with at least one type
};
// probability: M x T (DetectorPrediction::contact_probability), contacts: M x ceil(T / 8)
// bit rows (LabelledSamples::contacts) of the same R. InvalidArgument for shapes that do not
// match R, R < 1, or a threshold outside [0, 1]. O(M T).
ContactTypeStats contact_type_stats(const MatrixXfR& probability,
                                    const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic,
                                                        Eigen::RowMajor>& contacts,
                                    int regions, double threshold = 0.5);

struct DetectorEvaluation {
  std::int64_t samples = 0;
  double mse = 0;        // mean (Ssum - energy)^2, raw units (squared mesh units, squared)
  double mse_norm = 0;   // the same in normalised units (mse / energy_scale^2)
  double domain_mse_norm = 0;  // mean over samples and k of (S_k - t_k)^2, normalised (0 for nd)
  // Ranking on 4 M random pairs of distinct true energy (fixed pairing seed):
  double rank = 0;           // mean max(0, alpha - sign(E_j - E_i)(Ssum_j - Ssum_i)), normalised
  double rank_accuracy = 0;  // share of those pairs ordered correctly by Ssum
  std::int64_t rank_pairs = 0;
  double classify = 0;   // accuracy of probability >= 0.5, 0..1
  double fp_rate = 0;    // fp / (fp + tn): non-colliding called colliding (NaN: no free sample)
  double fn_rate = 0;    // fn / (fn + tp): colliding called free (NaN: no colliding sample)
  double collision_share = 0;  // share of colliding samples
  std::array<std::array<std::int64_t, 2>, 2> confusion{};  // [[tn, fp], [fn, tp]]
  double threshold = 0.5;   // colliding when probability >= threshold (classify, rates, confusion)
  // Threshold-free and operating-point figures (NaN when the samples hold one class only):
  double auc = 0;           // ROC area: P(p_colliding > p_free), ties counted half
  double fn_target = 0.02;  // the operating point that misses at most this share of collisions:
  double fn_target_threshold = 0;  //   the largest threshold with fn_rate <= fn_target,
  double fn_target_fp_rate = 0;    //   the fp_rate it costs
  double fn_target_classify = 0;   //   and its accuracy
  // Deferral to the exact detector (a cascade): codes with probability in [defer_lo, defer_hi)
  // are handed to the exact detector (decode + SelfCollisionDetector, always right), the rest
  // are answered by the network (p < defer_lo: free, p >= defer_hi: colliding). The band is
  // the one deferring the fewest samples whose combined answers reach accuracy
  // >= defer_accuracy and fn rate <= fn_target (on these samples; ties in probability are
  // never split). defer_lo / defer_hi are +infinity when no code is answered free /
  // colliding by the network; deferring everything always qualifies, so the band exists.
  double defer_accuracy = 0.97;  // the combined accuracy asked for
  // 0: the targets hold on these samples. C in [0.5, 1): for a band chosen here to be applied
  // elsewhere (a calibration set), they hold for the one-sided Wilson upper bounds at level C
  // of the error and fn rates (error_budget), a margin that grows as the samples get fewer.
  double defer_confidence = 0;
  double defer_lo = 0, defer_hi = 0;
  double defer_share = 0;        // share of samples deferred (exact checks per query)
  double defer_classify = 0;     // combined accuracy, fp rate (of the free samples) and
  double defer_fp_rate = 0;      //   fn rate (of the colliding samples); NaN when the class
  double defer_fn_rate = 0;      //   is absent
  // With EvaluateOptions::defer_band: that band's outcome on these samples.
  std::optional<DeferralOutcome> defer_applied;
  // The false negatives at `threshold` by the depth of the collision they miss (evaluate()
  // sets it, in energy quartiles).
  MissProfile misses;
  // The contact head's types (evaluate() sets it when the detector has the head and the
  // samples carry contact types of the same R; absent otherwise).
  std::optional<ContactTypeStats> contact_types;
};

// The most errors k in [0, n] that meet the rate target: k <= rate n (confidence 0), or,
// for confidence C in [0.5, 1), the one-sided Wilson score upper bound of k/n at level C is
// <= rate (z = the standard normal C-quantile). n >= 0; InvalidArgument for a rate outside
// [0, 1] or a confidence neither 0 nor in [0.5, 1). O(log n).
std::int64_t error_budget(std::int64_t n, double rate, double confidence = 0);

// The outcome of band [lo, hi) on `probability` against `colliding` (M each). O(M).
// InvalidArgument for sizes that differ or unless 0 <= lo <= hi (NaN refused, hi may be
// +infinity).
DeferralOutcome apply_deferral_band(const Eigen::VectorXf& probability,
                                    const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& colliding,
                                    double lo, double hi);

// The classification figures of `probability` against `colliding` (M each): sets the
// confusion, classify, fp/fn rates and collision_share at `threshold`, the AUC, the
// fn_target operating point and the deferral band for (defer_accuracy, fn_target) of `ev`
// (rank, mse and samples are left alone). O(M log M). InvalidArgument for sizes that differ
// or a threshold / target outside [0, 1].
void classification_metrics(const Eigen::VectorXf& probability,
                            const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& colliding,
                            double threshold, double fn_target, DetectorEvaluation& ev,
                            double defer_accuracy = 0.97, double defer_confidence = 0);

struct EvaluateOptions {
  double threshold = 0.5;   // colliding when P >= threshold
  double fn_target = 0.02;  // the operating point reported beside it
  double defer_accuracy = 0.97;  // the deferral band's accuracy target (DetectorEvaluation)
  double defer_confidence = 0;   // its confidence level (DetectorEvaluation::defer_confidence)
  // A band [lo, hi) chosen elsewhere, applied to these samples (evaluate's defer_applied).
  std::optional<std::array<double, 2>> defer_band;
};

// Evaluates on every row of `samples` (none: samples = 0 and no figures). Throws
// InvalidArgument on wrong column counts.
DetectorEvaluation evaluate(const CollisionDetectorNet& net, const LabelledSamples& samples,
                            const EvaluateOptions& options = {});
// Evaluates on exactly the rows `indices` of `samples` (repeats count twice). An empty list
// is refused (InvalidArgument), never read as "every row": a detector trained with
// train_fraction 1 has no validation split, and its training rows must not pass for one
// (evaluate_validation). Throws InvalidArgument on wrong column counts or indices out of range.
DetectorEvaluation evaluate(const CollisionDetectorNet& net, const LabelledSamples& samples,
                            const std::vector<std::int64_t>& indices,
                            const EvaluateOptions& options = {});
// On the detector's validation split of the samples it was trained on
// (net.validation_indices()); nullopt when it has none (train_fraction 1).
std::optional<DetectorEvaluation> evaluate_validation(const CollisionDetectorNet& net,
                                                      const LabelledSamples& samples,
                                                      const EvaluateOptions& options = {});

// libtorch intra-op threads for inference, OpenBLAS at one thread (train() sets them from its
// options; n > 1 wants OMP_WAIT_POLICY=PASSIVE, see EmbeddingOptions::threads).
void set_detector_threads(int n);

// The machine's single-precision matrix product rate (GFLOP/s) through the same libtorch and
// BLAS the detector uses, on the current thread count: the best of `repeats` products of
// n x n matrices (the roofline that bench-detect compares the detector's rate with).
double measure_sgemm_gflops(int n = 1024, int repeats = 5);

}  // namespace lcol
