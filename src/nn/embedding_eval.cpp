#include "nn/embedding_eval.h"

#include <Eigen/SVD>

namespace lcol {

namespace {

double rms(const Vertices& a, const Vertices& b) {
  return std::sqrt((a - b).rowwise().squaredNorm().mean());
}

ReconstructionErrors errors_of(const PoseSpace& space, const std::vector<Vertices>& meshes,
                               const Eigen::RowVectorXf& mean, const MatrixXfR& basis) {
  ReconstructionErrors e;
  e.poses = int(meshes.size());
  if (meshes.empty()) return e;
  const MatrixXfR Z = space.encode(meshes);
  const MatrixXfR X2 = space.embedding().decode(Z);
  const MatrixXfR X1 = space.embedding().decode_level1(Z);
  for (size_t i = 0; i < meshes.size(); ++i) {
    const Vertices& V = meshes[i];
    const Vec3 c = V.colwise().mean().transpose();
    e.level1 += rms(V, space.mesh_from_features(X1.row(Eigen::Index(i)).transpose(), c));
    e.bilevel += rms(V, space.mesh_from_features(X2.row(Eigen::Index(i)).transpose(), c));
    const Eigen::RowVectorXf x = space.features(V).transpose();
    const Eigen::RowVectorXf coeff = (x - mean) * basis.transpose();
    const Eigen::RowVectorXf xp = mean + coeff * basis;
    e.pca += rms(V, space.mesh_from_features(xp.transpose(), c));
  }
  e.level1 /= double(meshes.size());
  e.bilevel /= double(meshes.size());
  e.pca /= double(meshes.size());
  return e;
}

}  // namespace

EmbeddingEvaluation evaluate_embedding(const PoseSpace& space, const MatrixXfR& train_features,
                                       const std::vector<Vertices>& train_meshes,
                                       const std::vector<Vertices>& heldout_meshes) {
  EmbeddingEvaluation ev;
  const int dims = std::min<int>(space.latent_dim(), int(train_features.rows()));
  ev.pca_dims = dims;
  const Eigen::RowVectorXf mean = train_features.colwise().mean();
  const Eigen::MatrixXf centred = train_features.rowwise() - mean;
  Eigen::BDCSVD<Eigen::MatrixXf> svd(centred, Eigen::ComputeThinV);
  const MatrixXfR basis = svd.matrixV().leftCols(dims).transpose();  // dims x 9V
  ev.train = errors_of(space, train_meshes, mean, basis);
  ev.heldout = errors_of(space, heldout_meshes, mean, basis);
  return ev;
}

}  // namespace lcol
