// The stage-1 pose space of the pinched tube (tube_family(16, 1.0, 1.6)), trained in seconds
// with small_embedding_options(): many decoded samples of its 1.2x box turn inside out and
// self-collide, others do not. Shared by the dataset and response tests (header-only).
#pragma once
#include <cstdint>

#include "acap/features.h"
#include "nn/embedding.h"
#include "nn/pose_space.h"
#include "small_embedding.h"
#include "tube_family.h"

namespace lcol::test {

struct TubeModel {
  Family family;     // the training poses (family.rest: topology; poses[0]: the reference)
  PoseSpace space;
};

// `seed`: the embedding's seed (another seed gives another model of the same sizes).
inline TubeModel tube_model(std::uint64_t seed = 0) {
  Family fam = tube_family(16, 1.0, 1.6);
  const DeformationModel model(fam.rest.F, fam.poses[0]);
  const auto feats = acap_features(model, fam.poses);
  const FeatureScaling scaling = FeatureScaling::fit(feats);
  MatrixXfR X(Eigen::Index(fam.poses.size()), 9 * fam.rest.V.rows());
  for (size_t i = 0; i < fam.poses.size(); ++i)
    X.row(Eigen::Index(i)) = scaling.scale(feats[i]).transpose();
  EmbeddingOptions o = small_embedding_options();
  o.seed = seed;
  BilevelEmbedding emb = BilevelEmbedding::train(X, fam.rest.F, fam.poses[0], o, "");
  const MatrixXfR Z = emb.encode(X);
  PoseSpace space(TriMesh{fam.poses[0], fam.rest.F}, scaling, std::move(emb),
                  LatentBox::from_codes(Z));
  return TubeModel{std::move(fam), std::move(space)};
}

}  // namespace lcol::test
