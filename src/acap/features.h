// ACAP features ("as-consistent-as-possible", Gao et al. 2019): per vertex, the deformation
// gradient T_i = R_i S_i (polar decomposition) becomes 9 numbers
//   x_i = (r0, r1, r2, s00, s01, s02, s11, s12, s22)
// with r = log(R_i) an axis-angle vector (radians) and S_i symmetric. Shapes:
//   AcapFeatures: #V x 9 double, one pose; a dataset is std::vector<AcapFeatures> (N poses),
//   i.e. float [N, #V, 9] once scaled (FeatureScaling).
//
// Consistency. A rotation has the representations (theta + 2 pi k) n, k in Z (n, theta from
// the principal log, theta in [0, pi]). Within a pose, vertices are visited breadth-first
// over the 1-ring graph from a seed vertex and each takes the k that brings it closest to the
// mean of its already fixed neighbours, so that a twist of more than pi along a limb keeps
// growing instead of flipping. Across the dataset, poses are visited along a minimum
// spanning tree of the gradient distances rooted at the reference pose, and the seed of each
// pose takes the k closest to the seed's value in its parent pose: similar poses agree.
// If T_i has a negative determinant (an inverted vertex), R_i is still a rotation and S_i
// carries the reflection (one negative eigenvalue), so T_i = R_i S_i always holds.
#pragma once
#include <vector>

#include "acap/deformation.h"

namespace lcol {

using AcapFeatures = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;  // #V x 9

// Polar decomposition and principal logarithm, per vertex (no consistency step).
AcapFeatures acap_from_gradients_principal(const Gradients& T);
// Rotation vectors made consistent over the 1-ring graph (CSR), starting at `seed` whose
// value is the representation closest to `seed_reference`.
void make_rotations_consistent(AcapFeatures& X, const std::vector<int>& ring_offsets,
                               const std::vector<int>& ring_neighbours, int seed,
                               const Eigen::Vector3d& seed_reference);
// Inverse map: T_i = exp(r_i) S_i.
Gradients gradients_from_acap(const AcapFeatures& X);

struct AcapDatasetOptions {
  int seed_vertex = -1;  // -1: the vertex nearest to the reference centroid
};

// Features of every pose relative to model.reference(), consistent across the dataset.
std::vector<AcapFeatures> acap_features(const DeformationModel& model,
                                        const std::vector<Vertices>& poses,
                                        const AcapDatasetOptions& options = {});

struct FeatureScaling;
// Features of one new pose (not of the training set) made consistent with that set: its
// rotation logs take, among the seed's 2 pi branches, the one that puts them closest to the
// middle of the training ranges (sum of squared scaled rotation coordinates; `training` is
// the model's FeatureScaling). Unlike acap_features on a batch of new poses, the answer does
// not depend on which other poses come with it, and a pose turned past pi from the reference
// (a spinning body, a long twisted chain) gets the branch its training neighbours had.
AcapFeatures acap_features_like(const DeformationModel& model, const Vertices& V,
                                const FeatureScaling& training, const AcapDatasetOptions& options = {});

// Per-dimension affine map of the 9 #V feature dimensions to [-0.95, 0.95], fitted on a
// dataset (the scaling of Tan et al.). Constant dimensions (a range of at most
// kConstantWidth: the features are radians and stretch ratios, so this is rounding, e.g. the
// stretch of a rigidly skinned vertex) map to 0 and back to their value; dividing by such a
// range made a new pose's rounding-level deviation there (a pose saved with 4 decimals, or
// scaled by 1.001) an input of 1e6-1e9 to the encoder. Values of a new pose far outside the
// fitted range are clamped to +-kScaledLimit, where the encoder was never trained anyway.
struct FeatureScaling {
  static constexpr double kConstantWidth = 1e-9;
  static constexpr double kScaledLimit = 3.0;
  Eigen::VectorXd lo, hi;  // 9 #V, dimension 9 i + j = feature j of vertex i
  static FeatureScaling fit(const std::vector<AcapFeatures>& data);
  // x: #V x 9 -> float [9 #V], in [-0.95, 0.95] for data inside the fitted range and within
  // +-kScaledLimit always.
  Eigen::VectorXf scale(const AcapFeatures& x) const;
  AcapFeatures unscale(const Eigen::Ref<const Eigen::VectorXf>& y) const;
  int num_vertices() const { return int(lo.size() / 9); }
};

}  // namespace lcol
