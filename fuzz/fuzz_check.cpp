// libFuzzer target: what `lcollision check` does with a mesh file: read_obj, then the exact
// self-collision detector (hierarchy build on the mesh as its own reference, detect() with
// fold-overs). Degenerate meshes the readers accept (repeated vertices, zero-area and
// duplicate triangles, non-manifold fans, unused vertices) must not crash the detector.
#include <cmath>

#include "collision/self_collision.h"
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
  if (m.F.rows() > 2000) return 0;  // keep each run short; size is not what is tested here
  try {
    lcol::SelfCollisionDetector det(m.F, m.V);
    lcol::CollisionRequest req;
    req.adjacent = true;
    const lcol::CollisionResult r = det.detect(m.V, req);
    if (r.energy < 0 || !std::isfinite(r.energy)) lcol::fuzz::die("energy not finite or < 0");
    for (double d : r.depths)
      if (!(d >= 0) || !std::isfinite(d)) lcol::fuzz::die("depth not finite or < 0");
    for (const auto& p : r.pairs)
      if (!(p[0] < p[1]) || p[0] < 0 || p[1] >= m.F.rows()) lcol::fuzz::die("bad pair");
    if (det.collides(m.V) != r.colliding()) lcol::fuzz::die("collides() != detect().colliding()");
  } catch (const lcol::Error& e) {
    lcol::fuzz::check_error(e, "");
  }
  return 0;
}
