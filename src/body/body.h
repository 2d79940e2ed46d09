// The built-in rigged MakeHuman body (CC0): rest mesh, skeleton, skin weights, joint limits
// derived from the shipped motions, a deterministic pose sampler, and an optional decimated
// resolution.
//
//   lcol::Body body = lcol::Body::load();                       // full: 13380 vertices
//   lcol::BodyOptions o;  o.vertices = 2500;
//   lcol::Body low = lcol::Body::load(o);                       // decimated (CGAL, ~0.15 s)
//   lcol::Vertices V = low.sample(/*seed=*/7, /*index=*/42);    // depends only on (7, 42)
//   lcol::SelfCollisionDetector det(low.faces(), low.rest());
//
// Assets (folder `makehuman/` under the asset directory): body.obj (the skin: base-mesh
// vertices 1..13380 in order, quads split), base.obj (the full MakeHuman base mesh, whose
// helper vertices define the joints), default.mhskel, default_weights.mhw and the four .bvh
// motions (tpose, benchmark, walk1, dance1). The asset directory is $LCOL_ASSETS when set,
// otherwise the compiled-in LCOL_ASSET_DIR (<source>/assets).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "body/decimate.h"
#include "body/limits.h"
#include "body/sampler.h"
#include "body/skeleton.h"
#include "body/skinning.h"
#include "mesh/mesh.h"

namespace lcol {

// $LCOL_ASSETS if set and non-empty; else an installed program's PREFIX/share/lcollision/assets
// (mesh/share_dir.h) when it holds makehuman/body.obj; else the compiled-in asset folder (the
// source tree's assets/).
std::string default_asset_dir();

struct BodyOptions {
  std::string asset_dir;  // empty: default_asset_dir()
  int vertices = 0;       // 0 (or >= 13380): full resolution; else the decimation target
  SamplerOptions sampler;
};

class Body {
 public:
  // Loads and checks the assets (IoError / ParseError / TopologyError on problems), derives
  // the joint limits, and decimates when options.vertices asks for it.
  static Body load(const BodyOptions& options = {});

  bool decimated() const { return decimated_; }
  int num_vertices() const { return int(rest_.rows()); }
  const Vertices& rest() const { return rest_; }     // #V x 3, decimetres, +y up, +z front
  const Faces& faces() const { return faces_; }      // #F x 3
  const Skeleton& skeleton() const { return skinner_.skeleton(); }
  const SkinWeights& weights() const { return skinner_.weights(); }
  const JointLimits& limits() const { return limits_; }
  const SamplerOptions& sampler_options() const { return sampler_options_; }
  // For a decimated body: the full-resolution vertex each vertex descends from, the
  // simplification time and whether the mesh is closed. Empty / 0 for the full body.
  const DecimatedMesh& decimation() const { return decimation_; }
  // The motions the limits were derived from.
  const std::vector<BvhMotion>& motions() const { return motions_; }

  Vertices skin(const Pose& pose) const { return skinner_.skin(pose); }
  void skin(const Pose& pose, Vertices& out) const { skinner_.skin(pose, out); }
  PoseSampler sampler(std::uint64_t seed) const {
    return PoseSampler(skeleton(), limits_, seed, sampler_options_);
  }
  // Pose `index` of seed `seed` and its skinned vertices; both depend only on (seed, index)
  // (and the resolution, for the vertices).
  PoseSample sample_pose(std::uint64_t seed, std::uint64_t index) const {
    return sampler(seed).sample(index);
  }
  Vertices sample(std::uint64_t seed, std::uint64_t index) const {
    return skin(sample_pose(seed, index).pose);
  }

 private:
  bool decimated_ = false;
  Vertices rest_;
  Faces faces_;
  Skinner skinner_;
  JointLimits limits_;
  SamplerOptions sampler_options_;
  DecimatedMesh decimation_;
  std::vector<BvhMotion> motions_;
};

}  // namespace lcol
