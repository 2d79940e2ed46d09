// Reconstruction quality of a pose space, beside a PCA-on-ACAP baseline with the same number
// of latent dimensions (fitted on the same training features).
#pragma once
#include <string>
#include <vector>

#include "nn/pose_space.h"

namespace lcol {

struct ReconstructionErrors {
  // Mean over poses of the RMS vertex distance between a mesh and its reconstruction, in mesh
  // units (the reconstruction keeps the input's centroid; translation is not a feature).
  double level1 = 0, bilevel = 0, pca = 0;
  int poses = 0;
};

struct EmbeddingEvaluation {
  ReconstructionErrors train, heldout;
  int pca_dims = 0;
};

// `train_features`: the scaled training features (rows), used for the PCA basis.
EmbeddingEvaluation evaluate_embedding(const PoseSpace& space, const MatrixXfR& train_features,
                                       const std::vector<Vertices>& train_meshes,
                                       const std::vector<Vertices>& heldout_meshes);

}  // namespace lcol
