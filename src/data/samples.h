// Labelled latent samples (stage-2 training data), stored in HDF5.
//
// File layout (HDF5, readable from h5py; every dataset chunked along its first axis, row i
// = sample i of the run; sample i depends only on (seed, i)):
//   /zall           float32 [M, L]    latent codes Zall, L = latent_dim of the model
//   /domain_energy  float32 [M, K]    per-domain targets sum_i M[k,i] PDe[i], K = z0
//   /energy         float64 [M]       PDe-sum = sum over colliding pairs of PD^2 (mesh units^2)
//   /pairs          int32   [M]       number of colliding triangle pairs (sharing no vertex)
//   /colliding      uint8   [M]       1 if pairs > 0
//   /done           uint8   [M]       1 once row i is written (resume and merge use it)
//   /vertex_energy  float32 [S, #V]   optional: per-vertex PDe of samples 0..S-1
//   /clearance      float32 [M]       optional (augment --clearance): the vertex clearance of
//                                     collision/clearance.h, mesh units, >= 0
//   /contacts       uint8   [M, C]    optional (augment --contacts R): the contact types of
//                                     collision/contacts.h with R regions of the reference, one
//                                     bit row per sample, C = contact_row_bytes(R) (type t = bit
//                                     t % 8 of byte t / 8); all zero exactly when colliding is 0
// Root attributes: format = "lcollision-samples-1", seed, first (index of row 0 in the run),
// total (M of the whole run), latent_dim, z0, vertices, model_fingerprint (hash of the
// model's embedding file, so files of different models are never mixed), vertex_energy_samples
// (S; a shard holds the vertex_energy rows of its own samples below S), with /clearance
// clearance_points (P > 0) and clearance_exclusion (absent: no clearance), and with /contacts
// contact_regions (int32 R > 0; absent: no contacts).
//   Optional root attribute source: absent (or "uniform") for augment's files, whose row i is
// code i of the box for `seed`; "codes" for files of arbitrary labelled codes (label_codes,
// `lcollision active`): their rows were chosen by whoever wrote them (seed: that run's seed),
// `total` = `rows` is the capacity allocated at creation, and the rows are filled in order,
// so the done rows are a prefix. Such files are read (read_samples: the done prefix),
// trained on, evaluated and decoded like augment's, but never resumed by augment or merged.
//
// Writing: the datasets are created at full size with every chunk allocated (and zero-filled)
// up front, fixed chunk sizes, no time stamps, and the file is created under PATH.tmp and
// renamed. Afterwards a run only overwrites raw data in place (never HDF5 metadata): each
// block's rows, flush, then its `done` flags, flush. A killed run therefore leaves a readable
// file that loses at most the current block, and the finished file does not depend on block
// size, thread count, interruptions, or sharding followed by merge_samples (byte-identical).
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "nn/embedding.h"
#include "nn/fingerprint.h"

namespace lcol {

class PoseSpace;

// The `source` attribute of files of arbitrary labelled codes.
inline constexpr const char* kCodesSource = "codes";

struct LabelledSamples {
  MatrixXfR zall;                                            // M x L
  MatrixXfR domain_energy;                                   // M x K
  Eigen::VectorXd energy;                                    // M
  Eigen::VectorXi pairs;                                     // M
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> colliding;  // M
  Eigen::VectorXf clearance;                                 // M, or empty when not labelled
  // Contact types (collision/contacts.h) with `contact_regions` regions of the model's
  // reference: M x contact_row_bytes(R) bit rows; empty (and R = 0) when not labelled.
  int contact_regions = 0;
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> contacts;
  std::int64_t size() const { return zall.rows(); }
};

// Reads the finished rows of a samples file (all rows must be done; ParseError otherwise,
// naming the first missing row; a "codes" file gives its done prefix, possibly empty).
// Throws IoError/ParseError on unreadable or foreign files.
LabelledSamples read_samples(const std::string& path);

// The root attributes of a samples file, and how many of its rows are done.
struct SamplesInfo {
  std::uint64_t seed = 0;
  std::int64_t first = 0, total = 0, rows = 0;  // rows: samples in this file
  int latent_dim = 0, z0 = 0, vertices = 0;
  std::int64_t vertex_energy_samples = 0;
  std::string model_fingerprint;
  std::string source = "uniform";  // "uniform" (augment) or kCodesSource
  int clearance_points = 0;        // > 0: the file has /clearance (ClearanceOptions::points)
  double clearance_exclusion = 0;  // its ClearanceOptions::exclusion
  int contact_regions = 0;         // > 0: the file has /contacts with this many regions
  std::int64_t done = 0;           // rows done
  std::int64_t first_missing = -1;  // first row not done, -1 when complete
};
// Throws IoError (missing, unreadable) or ParseError (not a samples file).
SamplesInfo read_samples_info(const std::string& path);

// model_fingerprint(s) and ModelFingerprint: nn/fingerprint.h.

struct AugmentOptions {
  std::int64_t samples = 0;          // M of the whole run (> 0)
  std::uint64_t seed = 0;
  int shard_index = 0, shard_count = 1;  // rows [floor(i M / n), floor((i + 1) M / n))
  std::int64_t block = 256;          // samples decoded and checked per block (memory ~ block)
  std::int64_t vertex_energy = 0;    // S: store per-vertex PDe of samples 0..S-1
  // > 0: also label the clearance (collision/clearance.h) with these options.
  int clearance_points = 0;
  double clearance_exclusion = 0.12;
  // > 0: also label the contact types (collision/contacts.h) with this many regions.
  int contact_regions = 0;
  int threads = 0;                   // TBB workers (0: all cores)
  // Called from worker threads after each sample (thread-safe use only, e.g. a counter).
  std::function<void()> on_sample;
  // Called on the calling thread after each block is committed with the number of rows done;
  // returning false stops the run there (as an interruption would).
  std::function<bool(std::int64_t done, std::int64_t rows)> on_block;
};

struct AugmentSummary {
  std::int64_t first = 0, rows = 0;  // this file's range of the run
  std::int64_t resumed_at = 0;       // rows already done when the run started
  std::int64_t computed = 0;         // rows computed now
  std::int64_t colliding = 0;        // colliding samples among the rows computed now
  bool complete = false;
  double seconds = 0;                // wall time of the blocks (model loading excluded)
};

// `lcollision augment`: labels samples of the model's latent box into `out` (created, or
// resumed when it exists with the same attributes; InvalidArgument otherwise). Throws
// IoError/ParseError for a missing or damaged model or file, InvalidArgument for bad options.
AugmentSummary augment_samples(const std::string& model_dir, const std::string& out,
                               const AugmentOptions& options);

// `lcollision merge`: shards of one run (identical attributes except `first`, complete, tiling
// [0, total) exactly) into one file byte-identical to what a single run writes.
// InvalidArgument on overlaps, gaps, incomplete or mismatching shards.
void merge_samples(const std::vector<std::string>& shards, const std::string& out);

// The optional labels beyond the paper's (label_codes, create_codes_file; AugmentOptions has
// the same fields).
struct ExtraLabels {
  // > 0: the clearance (collision/clearance.h) with these options.
  int clearance_points = 0;
  double clearance_exclusion = 0.12;
  // > 0: the contact types (collision/contacts.h) with this many regions of the reference.
  int contact_regions = 0;
};

// Labels arbitrary codes (rows of Z, latent_dim() floats each) exactly as augment labels its
// box samples: PoseSpace decoding (bit-identical per row), the exact detector on the decoded
// mesh, pairs, colliding, energy and per-domain energies attention * vertex_energy. A row's
// labels depend on that row only (not on the others, the thread count or the order).
// `threads`: TBB workers (0: all cores); `on_sample` is called from the workers after each.
// extra.clearance_points > 0: also the clearance, else it stays empty; extra.contact_regions
// > 0: also the contact types (contacts, contact_regions), else they stay empty (R = 0).
// InvalidArgument for bad extra options.
LabelledSamples label_codes(const PoseSpace& space, const MatrixXfR& Z, int threads = 0,
                            const std::function<void()>& on_sample = {},
                            const ExtraLabels& extra = {});

// Pretraining targets of a detector (nn/detector.h, DetectorNetOptions::pretrain_targets):
// the region distances (collision/region_distances.h, `regions` geodesic regions of the
// reference, `keys` key vertices) of each row of Z decoded as label_codes decodes it, no
// collision test: float32 [#Z, R (R + 1) / 2], RegionDistances::targets per row. A row depends
// on that row only. threads: TBB workers (0: all cores); on_row is called from the workers
// after each row. InvalidArgument for codes of another width or non-finite codes, for bad R or
// keys.
MatrixXfR region_distance_targets(const PoseSpace& space, const MatrixXfR& Z, int regions, int keys,
                                  int threads = 0, const std::function<void()>& on_row = {});

// The unlabelled set a detector's trunk is pretrained on (train-detector --pretrain, active
// --pretrain): N box codes of their own seed and their region distance targets.
struct PretrainingSet {
  std::int64_t codes = 0;            // N (0: no pretraining)
  std::uint64_t seed = 246813579;    // box seed of the codes (use one the labels never used)
  int regions = 0;                   // R of the region distances (0: the caller's default)
  int keys = 256;                    // key vertices of the region distances
};
// Codes 0..N-1 of the model's box for p.seed (float32 [N, L]) and their
// region_distance_targets with R = p.regions, or default_regions when p.regions is 0.
struct PretrainingData {
  MatrixXfR codes, targets;
  int regions = 0;                   // the R used
};
PretrainingData pretraining_data(const PoseSpace& space, const PretrainingSet& p, int default_regions,
                                 int threads = 0, const std::function<void()>& on_row = {});

// Files of arbitrary labelled codes (source "codes", the layout above): created empty with
// room for `capacity` rows (attributes from the model, seed recorded as given, and
// `model_fingerprint`, the model's fingerprint as read with `space` (PoseSpace::load(dir,
// fingerprint); nn/fingerprint.h), recorded as the file's model; with
// /clearance when extra.clearance_points > 0, with /contacts when extra.contact_regions > 0) ...
void create_codes_file(const std::string& path, const std::string& model_fingerprint,
                       const PoseSpace& space, std::int64_t capacity, std::uint64_t seed,
                       const ExtraLabels& extra = {});
// ... rows [begin, begin + s.size()) written, flushed, then marked done (done rows after them
// are cleared first: a resumed writer continues from `begin`). InvalidArgument on a file
// that is not a codes file, rows beyond its capacity or mismatching columns, or samples
// without clearances for a file with /clearance, or without contact types of the file's
// regions for a file with /contacts (a file without them ignores them).
void write_codes_rows(const std::string& path, std::int64_t begin, const LabelledSamples& s);
// ... or written in one go (capacity = s.size(); PATH.part, then renamed).
void write_codes_file(const std::string& path, const std::string& model_fingerprint,
                      const PoseSpace& space, const LabelledSamples& s, std::uint64_t seed);

// `lcollision decode`: meshes of samples [a, b) (indices of the run, inside the file's range,
// all done) to DIR/<index>.obj and DIR/labels.json {"<index>": {colliding, pairs, energy}}.
void decode_samples(const std::string& model_dir, const std::string& data, std::int64_t a,
                    std::int64_t b, const std::string& out_dir);

}  // namespace lcol
