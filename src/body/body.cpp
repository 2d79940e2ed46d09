#include "body/body.h"

#include <cstdlib>
#include <filesystem>

#include "mesh/errors.h"
#include "mesh/io.h"
#include "mesh/share_dir.h"

#ifndef LCOL_ASSET_DIR
#define LCOL_ASSET_DIR "assets"
#endif

namespace lcol {

std::string default_asset_dir() {
  const char* env = std::getenv("LCOL_ASSETS");
  if (env && *env) return env;
  // An installed program's copy (PREFIX/share/lcollision/assets), then the source tree's.
  const std::string share = installed_share_dir();
  std::error_code ec;
  if (!share.empty() && std::filesystem::is_regular_file(share + "/assets/makehuman/body.obj", ec))
    return share + "/assets";
  return LCOL_ASSET_DIR;
}

Body Body::load(const BodyOptions& o) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(o.asset_dir.empty() ? default_asset_dir() : o.asset_dir) / "makehuman";
  auto file = [&](const char* name) { return (dir / name).string(); };

  Body b;
  const TriMesh skin = read_obj(file("body.obj"));
  const Vertices base = read_obj_vertex_positions(file("base.obj"));
  if (base.rows() < skin.V.rows() || base.topRows(skin.V.rows()) != skin.V)
    throw TopologyError(file("body.obj") + ": vertices are not the first " +
                        std::to_string(skin.V.rows()) + " vertices of " + file("base.obj"));
  const Skeleton skel = Skeleton::from_mhskel(file("default.mhskel"), base);
  SkinWeights w = read_mhw(file("default_weights.mhw"), skel, int(skin.V.rows()));
  for (const char* m : {"tpose.bvh", "benchmark.bvh", "walk1.bvh", "dance1.bvh"})
    b.motions_.push_back(read_bvh(file(m)));
  b.limits_ = derive_joint_limits(skel, b.motions_);
  b.sampler_options_ = o.sampler;

  if (o.vertices > 0 && o.vertices < skin.V.rows()) {
    DecimationOptions d;
    d.target_vertices = o.vertices;
    b.decimation_ = decimate_mesh(skin.V, skin.F, d);
    SkinWeights dw = transfer_weights(skin.V, skin.F, w, b.decimation_.V, b.decimation_.source_vertex);
    b.decimated_ = true;
    b.rest_ = b.decimation_.V;
    b.faces_ = b.decimation_.F;
    b.skinner_ = Skinner(skel, std::move(dw), b.rest_);
  } else {
    b.rest_ = skin.V;
    b.faces_ = skin.F;
    b.skinner_ = Skinner(skel, std::move(w), b.rest_);
  }
  return b;
}

}  // namespace lcol
