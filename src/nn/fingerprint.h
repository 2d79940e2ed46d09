// Model fingerprints: which model folder (train-embedding's) a detector or a samples file
// belongs to. Plain file hashing: no libtorch, no HDF5.
#pragma once
#include <string>

namespace lcol {

// FNV-1a 64 of MODEL_DIR/embedding.pt, scaling.bin and reference.obj, in that order, as 16
// hex digits (the model_fingerprint attribute). The reference carries the family's units:
// models of one family trained in metres and in millimetres have byte-identical embeddings
// and scalings (ACAP features do not see a uniform scale) but decode to different meshes.
std::string model_fingerprint(const std::string& model_dir);
// Both fingerprints of a model, read in one pass: `current` (model_fingerprint) and `legacy`
// (embedding.pt alone, what files written before session 22 record; they stay usable).
struct ModelFingerprint {
  std::string current, legacy;
  // Does a file recording `recorded` belong to this model?
  bool matches(const std::string& recorded) const { return recorded == current || recorded == legacy; }
  // The fingerprint such a file keeps when resumed: its own legacy one, or the current one.
  const std::string& kept_by(const std::string& recorded) const {
    return recorded == legacy ? legacy : current;
  }
};
ModelFingerprint model_fingerprints(const std::string& model_dir);

}  // namespace lcol
