#include "nn/fingerprint.h"

#include <fstream>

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

}  // namespace lcol
