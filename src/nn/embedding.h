// Stage 1 of LCollision: the bilevel mesh autoencoder over scaled ACAP features.
//
// Shapes (float32, row-major Eigen so that a pose is one contiguous row):
//   X: N x 9#V  scaled ACAP features (acap/features.h FeatureScaling), entry 9 i + j = feature
//      j of vertex i, in [-0.95, 0.95] on the training data.
//   Z: N x latent_dim(), Zall = (Z0, Z1, ..., Z_|Z0|), |Z0| = z0, each |Zk| = z2, so
//      latent_dim() = z0 + z0 * z2.
//   attention(): z0 x #V, M[k, i] = sum_j C[k, j, i]^2 / sum_k' sum_j C[k', j, i]^2 (columns
//      sum to one: a soft assignment of vertex i to the z0 domains, the paper's Figure 2).
//
// Level 1 (Tan et al. 2018, localized deformation components), on the deviation from the
// training mean: a graph convolution
//   h_i = tanh(x_i Ws + mean_{j in N(i)} x_j Wn + b)
// then a fully connected layer Z0 = C h (C: z0 x 9#V, no bias); the decoder is mirrored with
// tied weights (h' = C^T Z0, then its own linear graph convolution, plus the mean). The loss is the squared
// reconstruction error plus `sparsity` * (1/z0) sum_k sum_i Lambda[k,i] ||C[k,:,i]||_2 (group
// sparsity per vertex), with Lambda[k,i] rising from 0 to 1 as the geodesic distance of i from
// the centre of component k (its largest ||C[k,:,i]||) goes from dmin to dmax (fractions of
// the largest such distance), recomputed every 50 epochs: each latent dimension controls one
// local region.
// Level 2: z0 autoencoders of the same form (own weights, linear output), the k-th encoding
// the masked residual X_k = M[k] * (X - X0bar) into Z_k and decoding M[k] * dec_k(Z_k); the
// reconstruction is X0bar + sum_k M[k] * dec_k(Z_k). Level 1 is trained first, then frozen
// while level 2 trains.
//
// Determinism: the same options (seed, thread count) on the same data give bit-identical
// weights. Checkpoints are written atomically and training resumes from them.
#pragma once
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "mesh/mesh.h"
#include "mesh/errors.h"

namespace lcol {

using MatrixXfR = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// X = Z * A + c for the affine decoder of a trained embedding, evaluated without libtorch:
// every output entry is c_j + sum_l z_l A_lj summed in order l = 0, 1, ..., so a row's result
// is bit-identical whatever the batch it is in (the labels of sample i depend on i only) and
// the work is one pass over A per block of rows (cache-blocked over columns).
class AffineDecoder {
 public:
  AffineDecoder() = default;
  AffineDecoder(MatrixXfR A, Eigen::RowVectorXf c);
  int latent_dim() const { return int(A_.rows()); }
  int features() const { return int(A_.cols()); }  // 9#V
  // Z: N x latent_dim() -> N x 9#V.
  MatrixXfR decode(const MatrixXfR& Z) const;
  void decode(const float* z, float* x) const;  // one row
  const MatrixXfR& A() const { return A_; }
  const Eigen::RowVectorXf& c() const { return c_; }

 private:
  MatrixXfR A_;
  Eigen::RowVectorXf c_;
};


struct EmbeddingOptions {
  int z0 = 10;            // |Z0|: domains (paper: 10 for SCAPE, 12 for Swing/Jumping)
  int z2 = 4;             // |Zk| of each level-2 autoencoder (the paper does not give it)
  int epochs1 = 300;      // level-1 epochs (SCAPE: level 1 matches PCA(10) by then)
  int epochs2 = 800;      // level-2 epochs
  int batch = 16;
  double lr = 1e-3;       // Adam
  double sparsity = 5.0;  // group-sparsity weight on C (SCAPE: mean max attention 0.27 at 0.5, 0.46 at 5, 0.56 at 30)
  double dmin = 0.2, dmax = 0.4;
  std::uint64_t seed = 0;
  // libtorch intra-op threads (results are reproducible per count; OpenBLAS stays at one).
  // n > 1 wants OMP_WAIT_POLICY=PASSIVE in the process environment (the CLI sets it): with
  // libgomp's spinning default two threads on busy cores are several times slower than one.
  int threads = 1;
  int checkpoint_every = 100;  // epochs
};

struct TrainProgress {
  int level = 1;  // 1 or 2
  int epoch = 0, epochs = 0;
  double loss = 0;
};

// A training checkpoint written for other data (features, reference) or options: train()
// throws it before any epoch, naming the file; resuming from it would mix two trainings.
class CheckpointMismatch : public Error {
 public:
  explicit CheckpointMismatch(const std::string& checkpoint)
      : Error(checkpoint + ": checkpoint is for other data or options; remove it to restart"), file_(checkpoint) {}
  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

class BilevelEmbedding {
 public:
  BilevelEmbedding();
  ~BilevelEmbedding();
  BilevelEmbedding(BilevelEmbedding&&) noexcept;
  BilevelEmbedding& operator=(BilevelEmbedding&&) noexcept;

  // Trains on X (N x 9#V) for the mesh topology F with reference pose `reference` (used for
  // the graph and the geodesic distances). If `checkpoint` is not empty, training state is
  // saved there every options.checkpoint_every epochs (atomically) and resumed from it when
  // it exists and matches (same data and options); a mismatching one throws CheckpointMismatch.
  static BilevelEmbedding train(const MatrixXfR& X, const Faces& F, const Vertices& reference,
                                const EmbeddingOptions& options, const std::string& checkpoint,
                                const std::function<void(const TrainProgress&)>& progress = {});

  MatrixXfR encode(const MatrixXfR& X) const;          // N x latent_dim()
  MatrixXfR decode(const MatrixXfR& Z) const;          // N x 9#V, both levels
  MatrixXfR decode_level1(const MatrixXfR& Z) const;   // N x 9#V, from the Z0 part of Z only
  MatrixXfR attention() const;                         // z0 x #V
  // The decoder is affine in Z (tied products and linear graph convolutions only):
  // decode(Z) == Z * A + c up to float rounding. A: latent_dim() x 9#V, c: 9#V, evaluated
  // once from decode(0) and decode(e_l); see AffineDecoder for the fast, batch-independent use.
  AffineDecoder affine_decoder() const;

  int z0() const;
  int z2() const;
  int latent_dim() const;
  int num_vertices() const;

  // A single file holding the options and all weights; written to PATH.tmp then renamed.
  void save(const std::string& path) const;
  // Throws Error if the file is not an embedding, TopologyError if it was trained for another
  // number of vertices than `expected_vertices` (when > 0).
  static BilevelEmbedding load(const std::string& path, int expected_vertices = 0);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace lcol
