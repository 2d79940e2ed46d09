// Pose sampler: determinism, limits, variety.
#include <gtest/gtest.h>

#include <cstring>
#include <set>

#include "body/sampler.h"
#include "body_fixture.h"
#include "mesh/errors.h"

namespace lcol {
namespace {

using test::decimated_body;
using test::full_body;

TEST(Sampler, DeterministicPerSeedAndIndex) {
  const Body& b = decimated_body();
  const Vertices a = b.sample(42, 7);
  const Vertices c = b.sample(42, 7);
  ASSERT_EQ(a.rows(), c.rows());
  EXPECT_EQ(0, std::memcmp(a.data(), c.data(), sizeof(double) * size_t(a.size())));  // bitwise
  // Pose i does not depend on which other poses were drawn, nor on the sampler object.
  const PoseSampler s = b.sampler(42);
  for (int i = 0; i < 7; ++i) s.sample(std::uint64_t(i) * 1000);
  const PoseSample p7 = s.sample(7);
  EXPECT_EQ(0, std::memcmp(b.skin(p7.pose).data(), a.data(), sizeof(double) * size_t(a.size())));
  // Different seeds or indices give different poses.
  EXPECT_GT((b.sample(43, 7) - a).cwiseAbs().maxCoeff(), 1e-3);
  EXPECT_GT((b.sample(42, 8) - a).cwiseAbs().maxCoeff(), 1e-3);
  // Full and decimated bodies share the pose stream.
  const PoseSample pf = full_body().sample_pose(42, 7);
  for (size_t k = 0; k < pf.euler.size(); ++k) EXPECT_EQ(pf.euler[k], p7.euler[k]);
}

TEST(Sampler, ReferenceValuesAreStable) {
  // Guards the cross-platform stream: mt19937_64 is fully specified and the uniforms are made
  // by hand from its raw output. (If the sampler is changed on purpose, update these values.)
  const PoseSample p = full_body().sample_pose(1, 0);
  const Skeleton& s = full_body().skeleton();
  EXPECT_STREQ(pose_kind_name(p.kind), "free");
  const Vec3 e = p.euler[size_t(s.index("upperarm01.L"))];
  EXPECT_NEAR(e.x(), -0.93371264469749404, 1e-12);
  EXPECT_NEAR(e.y(), -0.31276517297381784, 1e-12);
  EXPECT_NEAR(e.z(), -0.47804674276708126, 1e-12);
}

TEST(Sampler, RespectsLimitsAndCoversTheTemplates) {
  const Body& b = full_body();
  const PoseSampler s = b.sampler(5);
  std::set<PoseKind> kinds;
  for (std::uint64_t i = 0; i < 600; ++i) {
    const PoseSample p = s.sample(i);
    kinds.insert(p.kind);
    ASSERT_TRUE(b.limits().contains(p.euler)) << "pose " << i;
    for (int k = 0; k < b.skeleton().num_bones(); ++k) {
      const bool fixed = b.limits().bones[size_t(k)].fixed();
      if (fixed) {
        ASSERT_EQ(p.pose.rotations[size_t(k)], Eigen::Matrix3d::Identity());
      } else {
        ASSERT_LT((p.pose.rotations[size_t(k)] - euler_matrix(p.euler[size_t(k)])).norm(), 1e-15);
      }
    }
  }
  EXPECT_EQ(kinds.size(), 7u);  // free + the six templates
}

TEST(Sampler, RejectsLimitsWithoutTheRestPose) {
  const Body& b = full_body();
  JointLimits L = b.limits();
  L.bones[size_t(b.skeleton().index("lowerarm01.L"))].axis[0] = {0.1, 0.5};
  EXPECT_THROW(PoseSampler(b.skeleton(), L, 1), InvalidArgument);
  L.bones.pop_back();
  EXPECT_THROW(PoseSampler(b.skeleton(), L, 1), InvalidArgument);
}

}  // namespace
}  // namespace lcol
