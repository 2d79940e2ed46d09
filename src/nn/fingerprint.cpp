#include "nn/fingerprint.h"

#include "mesh/errors.h"
#include "mesh/input_file.h"
#include "mesh/json_file.h"
#include "mesh/hash.h"

namespace lcol {

InputFile open_model_file(const std::string& model_dir, const std::string& name) {
  const std::string path = model_dir + "/" + name;
  try {
    return InputFile(path);
  } catch (const IoError& e) {
    throw IoError(path, e.detail() + " (is " + model_dir + " a model folder from train-embedding?)");
  }
}

nlohmann::json read_model_json(const std::string& model_dir) {
  return parse_json_text(open_model_file(model_dir, "model.json").read_all(), model_dir + "/model.json");
}

ModelFingerprint model_fingerprints(const std::string& model_dir) {
  // FNV-1a 64 of the files in turn (one running hash); the legacy value is its state after
  // embedding.pt.
  ModelFingerprint out;
  Fnv1a64 h;
  char buf[1 << 16];
  for (const char* name : {"embedding.pt", "scaling.bin", "reference.obj"}) {
    const std::string path = model_dir + "/" + name;
    InputFile f = open_model_file(model_dir, name);
    for (std::size_t n; (n = f.read(buf, sizeof buf)) > 0;) h.add(buf, n);
    if (out.legacy.empty()) out.legacy = h.hex();
  }
  out.current = h.hex();
  return out;
}

std::string model_fingerprint(const std::string& model_dir) { return model_fingerprints(model_dir).current; }

std::string model_meta_bytes(const std::string& model_dir) {
  try {
    return read_input_file(model_dir + "/model.json");
  } catch (const IoError&) {
    return "";
  }
}

void throw_model_changed(const std::string& model_dir) {
  throw IoError(model_dir, "the model folder changed while it was read (another train-embedding writing it?); "
                           "rerun when it is done");
}

}  // namespace lcol
