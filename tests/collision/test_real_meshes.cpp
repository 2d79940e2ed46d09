// Our exact detector against FCL (two ways), against brute force and with culling on/off, on
// the real families and on poses perturbed to collide. Skipped without ../shared/data.
#include <gtest/gtest.h>

#include <filesystem>

#include "collision/fcl_baseline.h"
#include "collision/self_collision.h"
#include "mesh/family.h"
#include "test_meshes.h"

using namespace lcol;
namespace fs = std::filesystem;

namespace {

const std::string kData = LCOL_SHARED_DATA;

const MeshFamily* family(const std::string& name) {
  static std::map<std::string, MeshFamily> cache;
  if (!fs::exists(kData + "/" + name)) return nullptr;
  auto it = cache.find(name);
  if (it == cache.end()) it = cache.emplace(name, load_family(kData + "/" + name)).first;
  return &it->second;
}

// Linear extrapolation between two poses: joints bend further than captured, so limbs press
// into the body (the kind of pose a decoder produces off the data).
Vertices extrapolate(const Vertices& a, const Vertices& b, double t) { return a + t * (b - a); }

}  // namespace

TEST(RealMeshes, ScapeAllPosesEqualFclBothWays) {
  const MeshFamily* fam = family("scape");
  if (!fam) GTEST_SKIP() << "no scape data";
  SelfCollisionDetector det(fam->F, fam->poses[0]);
  int colliding = 0;
  for (size_t i = 0; i < fam->poses.size(); ++i) {
    const auto ours = det.detect(fam->poses[i]).pairs;
    EXPECT_EQ(ours, fcl_self_traversal_collisions(fam->poses[i], fam->F)) << fam->files[i];
    colliding += !ours.empty();
  }
  EXPECT_EQ(colliding, 2);
  // The paper's way of using FCL is slow (tens of ms): a subset of poses, colliding ones in.
  for (size_t i : {0, 7, 30, 70})
    EXPECT_EQ(det.detect(fam->poses[i]).pairs, fcl_paper_self_collisions(fam->poses[i], fam->F))
        << fam->files[i];
}

TEST(RealMeshes, SambaFrames100To149EqualFcl) {
  const MeshFamily* fam = family("vlasic-samba");
  if (!fam) GTEST_SKIP() << "no samba data";
  SelfCollisionDetector det(fam->F, fam->poses[0]);
  int colliding = 0;
  for (size_t i = 100; i < 150; ++i) {
    const auto ours = det.detect(fam->poses[i]).pairs;
    EXPECT_EQ(ours, fcl_self_traversal_collisions(fam->poses[i], fam->F)) << fam->files[i];
    colliding += !ours.empty();
  }
  EXPECT_EQ(colliding, 34);
  for (size_t i : {101, 140})
    EXPECT_EQ(det.detect(fam->poses[i]).pairs, fcl_paper_self_collisions(fam->poses[i], fam->F));
}

TEST(RealMeshes, PerturbedScapePosesEqualFclAndBruteForce) {
  const MeshFamily* fam = family("scape");
  if (!fam) GTEST_SKIP() << "no scape data";
  SelfCollisionDetector det(fam->F, fam->poses[0]);
  DetectorOptions no_cull;
  no_cull.normal_cone_culling = false;
  SelfCollisionDetector plain(fam->F, fam->poses[0], no_cull);
  size_t total = 0, most = 0;
  Vertices worst;
  for (int k = 0; k < 12; ++k) {
    const size_t a = (7 * k) % fam->poses.size(), b = (13 * k + 5) % fam->poses.size();
    Vertices V = extrapolate(fam->poses[a], fam->poses[b], 1.6 + 0.1 * k);
    if (k % 3 == 0) lcol::testing::jitter(V, 2e-3, 1000 + k);  // 2 mm noise: many local crossings
    const auto ours = det.detect(V).pairs;
    EXPECT_EQ(ours, fcl_self_traversal_collisions(V, fam->F)) << "perturbed " << k;
    EXPECT_EQ(ours, plain.detect(V).pairs) << "perturbed " << k;
    total += ours.size();
    if (ours.size() > most) most = ours.size(), worst = V;
  }
  EXPECT_GT(total, 200u);
  // The most colliding perturbed pose against the O(F^2) reference, with fold-overs.
  const Vertices& V = worst;
  CollisionRequest adj;
  adj.adjacent = true;
  const CollisionResult bf = brute_force_self_collisions(V, fam->F, adj);
  const CollisionResult ours = det.detect(V, adj);
  EXPECT_FALSE(bf.pairs.empty());
  EXPECT_EQ(ours.pairs, bf.pairs);
  EXPECT_EQ(ours.adjacent_pairs, bf.adjacent_pairs);
  EXPECT_EQ(ours.depths, bf.depths);
}

TEST(RealMeshes, ScapeCollidingPosesMatchBruteForce) {
  const MeshFamily* fam = family("scape");
  if (!fam) GTEST_SKIP() << "no scape data";
  SelfCollisionDetector det(fam->F, fam->poses[0]);
  for (size_t i : {7, 70}) {  // 8.obj and 71.obj collide
    CollisionRequest adj;
    adj.adjacent = true;
    const CollisionResult bf = brute_force_self_collisions(fam->poses[i], fam->F, adj);
    const CollisionResult ours = det.detect(fam->poses[i], adj);
    EXPECT_EQ(ours.pairs, bf.pairs);
    EXPECT_EQ(ours.adjacent_pairs, bf.adjacent_pairs);
    EXPECT_GT(ours.energy, 0.0);
  }
}
