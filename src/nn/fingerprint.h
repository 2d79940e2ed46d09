// Model fingerprints: which model folder (train-embedding's) a detector or a samples file
// belongs to. Plain file hashing: no libtorch, no HDF5.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "mesh/input_file.h"

namespace lcol {

// MODEL_DIR/NAME opened for reading (InputFile: a special file is refused at once); its
// IoError adds "(is MODEL_DIR a model folder from train-embedding?)".
InputFile open_model_file(const std::string& model_dir, const std::string& name);
// MODEL_DIR/model.json parsed: the IoError of open_model_file, or ParseError (json_file.h).
nlohmann::json read_model_json(const std::string& model_dir);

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

// The bytes of MODEL_DIR/model.json ("" when it cannot be read).
std::string model_meta_bytes(const std::string& model_dir);
// The IoError of read_model_consistently when the folder kept changing.
[[noreturn]] void throw_model_changed(const std::string& model_dir);

// Runs read() (which reads MODEL_DIR's files and returns what it made of them) between two
// readings of the folder's fingerprints and model.json, and sets `fingerprint`, so that the
// value and the fingerprint belong to one model: when the folder changed meanwhile (another
// train-embedding writing it), reads again, at most 3 times, then IoError. A plain read
// followed by model_fingerprints() could pair one model's fingerprint with another's files.
template <class Read>
auto read_model_consistently(const std::string& model_dir, ModelFingerprint& fingerprint, Read&& read) {
  for (int attempt = 0; attempt < 3; ++attempt) {
    const ModelFingerprint before = model_fingerprints(model_dir);
    const std::string meta = model_meta_bytes(model_dir);
    auto value = read();
    if (model_fingerprints(model_dir).current == before.current && model_meta_bytes(model_dir) == meta) {
      fingerprint = before;
      return value;
    }
  }
  throw_model_changed(model_dir);
}

}  // namespace lcol
