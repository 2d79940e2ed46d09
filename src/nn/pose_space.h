// The learned pose space of a mesh family: reference mesh, ACAP reconstruction, feature
// scaling, the bilevel embedding and the latent sampling box, stored in one model folder.
//
// MODEL_DIR/
//   model.json      metadata: vertices, faces, z0, z2, latent_dim, box (lo, hi), files, report
//   reference.obj   the reference pose and the face list (the topology)
//   scaling.bin     per-dimension feature ranges (FeatureScaling), little-endian doubles
//   embedding.pt    the bilevel autoencoder (embedding.h)
// Shapes: Z is float N x latent_dim() (rows are Zall codes); meshes are Vertices #V x 3.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "acap/features.h"
#include "nn/embedding.h"
#include "nn/fingerprint.h"

namespace lcol {

struct LatentBox {
  Eigen::VectorXf lo, hi;  // latent_dim()
  // The paper's box [1.2 min, 1.2 max] of the training codes per coordinate; where the
  // training range does not contain 0 the range is widened by 1.2 about its midpoint instead.
  static LatentBox from_codes(const MatrixXfR& Z, double factor = 1.2);
  // The box of a model folder (MODEL_DIR/model.json) without loading the rest of the model;
  // IoError / ParseError as PoseSpace::load.
  static LatentBox load(const std::string& model_dir);
  // n codes uniform in the box; code i depends only on (seed, i).
  MatrixXfR sample(std::uint64_t seed, std::int64_t first, std::int64_t n) const;
  // How far z (latent_dim() floats) lies outside the box: the largest over the coordinates of
  // max(lo - z, z - hi, 0) / (hi - lo), in widths of that coordinate's box (0 inside; a
  // coordinate of zero width counts its distance in units of 1). Where it is > 0 the detector
  // answers beyond what it was trained on.
  double excess(const float* z) const;
};

class PoseSpace {
 public:
  PoseSpace(TriMesh reference, FeatureScaling scaling, BilevelEmbedding embedding, LatentBox box);
  // Loads a model folder; throws IoError/ParseError/Error on missing or damaged files and
  // TopologyError when the parts disagree.
  static PoseSpace load(const std::string& model_dir);
  // load() with the folder's fingerprints (nn/fingerprint.h), read so that the two belong
  // together: the fingerprints and model.json are read before and after the load, and a
  // folder that changed meanwhile (another train-embedding writing it) is read again, up to 3
  // times, then IoError. A plain load() followed by model_fingerprints() could pair one
  // model's fingerprint with another's weights.
  static PoseSpace load(const std::string& model_dir, ModelFingerprint& fingerprint);
  // Writes the folder (each file atomically).
  void save(const std::string& model_dir, const std::string& extra_json = "{}") const;

  const Faces& faces() const { return reference_.F; }
  const Vertices& reference() const { return reference_.V; }
  const DeformationModel& deformation() const { return *deformation_; }
  const FeatureScaling& scaling() const { return scaling_; }
  const BilevelEmbedding& embedding() const { return embedding_; }
  const LatentBox& box() const { return box_; }
  int latent_dim() const { return embedding_.latent_dim(); }

  // Scaled features of a mesh (#V x 3), as one row of 9 #V floats; its rotation branch is
  // chosen against the training ranges (acap_features_like), so each mesh is encoded alone.
  Eigen::VectorXf features(const Vertices& V) const;
  // Codes of meshes (each as features() gives it).
  MatrixXfR encode(const std::vector<Vertices>& meshes) const;
  // Meshes of codes (TBB-parallel over the rows), centroid at the reference's. Decoding goes
  // through the embedding's affine decoder (no libtorch; a row's mesh is bit-identical
  // whatever else is decoded with it).
  std::vector<Vertices> decode(const MatrixXfR& Z) const;
  Vertices decode_one(const float* z) const;  // z: latent_dim() floats
  const AffineDecoder& decoder() const { return decoder_; }
  // Mesh from scaled features (one row of 9 #V floats).
  Vertices mesh_from_features(const Eigen::Ref<const Eigen::VectorXf>& x) const;
  Vertices mesh_from_features(const Eigen::Ref<const Eigen::VectorXf>& x, const Vec3& centroid) const;

 private:
  TriMesh reference_;
  std::shared_ptr<DeformationModel> deformation_;
  FeatureScaling scaling_;
  BilevelEmbedding embedding_;
  LatentBox box_;
  AffineDecoder decoder_;
};

// Binary file of the feature ranges: "LCOLSCAL", uint64 count, count lo doubles, count hi.
void save_scaling(const std::string& path, const FeatureScaling& s);
FeatureScaling load_scaling(const std::string& path);

}  // namespace lcol
