#include "nn/fingerprint.h"

#include <fstream>
#include <iterator>

#include "mesh/errors.h"
#include "mesh/hash.h"

namespace lcol {

ModelFingerprint model_fingerprints(const std::string& model_dir) {
  // FNV-1a 64 of the files in turn (one running hash); the legacy value is its state after
  // embedding.pt.
  ModelFingerprint out;
  Fnv1a64 h;
  char buf[1 << 16];
  for (const char* name : {"embedding.pt", "scaling.bin", "reference.obj"}) {
    const std::string path = model_dir + "/" + name;
    std::ifstream f(path, std::ios::binary);
    if (!f) throw IoError(path, "cannot open (is " + model_dir + " a model folder from train-embedding?)");
    while (f) {
      f.read(buf, sizeof buf);
      h.add(buf, size_t(f.gcount()));
    }
    if (out.legacy.empty()) out.legacy = h.hex();
  }
  out.current = h.hex();
  return out;
}

std::string model_fingerprint(const std::string& model_dir) { return model_fingerprints(model_dir).current; }

std::string model_meta_bytes(const std::string& model_dir) {
  std::ifstream in(model_dir + "/model.json", std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

void throw_model_changed(const std::string& model_dir) {
  throw IoError(model_dir, "the model folder changed while it was read (another train-embedding writing it?); "
                           "rerun when it is done");
}

}  // namespace lcol
