// libFuzzer target: what `lcollision acap roundtrip --family` does with one mesh file:
// read_obj, the ACAP deformation model on it as its own reference (cotangent fit, sparse
// factorisation), the features of the pose and the reconstruction back. Degenerate meshes
// the readers accept must give a typed error or a finite result, never a crash.
#include <cmath>

#include "acap/deformation.h"
#include "acap/features.h"
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static lcol::fuzz::MemFile file;
  const std::string& path = file.write(data, size);
  lcol::TriMesh m;
  try {
    m = lcol::read_obj(path);
  } catch (const lcol::Error& e) {
    lcol::fuzz::check_error(e, path);
    return 0;
  }
  lcol::fuzz::check_mesh(m);
  if (m.V.rows() > 500) return 0;  // keep each run short
  try {
    const lcol::DeformationModel model(m.F, m.V);
    const std::vector<lcol::AcapFeatures> X = lcol::acap_features(model, {m.V});
    const lcol::Vertices W =
        model.reconstruct(lcol::gradients_from_acap(X[0]), m.V.colwise().mean().transpose());
    if (W.rows() != m.V.rows()) lcol::fuzz::die("reconstruction has the wrong size");
    if (!W.allFinite()) lcol::fuzz::die("reconstruction is not finite");
  } catch (const lcol::Error& e) {
    lcol::fuzz::check_error(e, "");
  }
  return 0;
}
