// Linear blend skinning: identity, a rotated forearm, mirror symmetry, Euler conventions.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>

#include "body/skinning.h"
#include "body_fixture.h"
#include "mesh/errors.h"

namespace lcol {
namespace {

using test::decimated_body;
using test::full_body;

constexpr double kDeg = 3.14159265358979323846 / 180;

TEST(Skinning, IdentityPoseReproducesTheRestMesh) {
  for (const Body* b : {&full_body(), &decimated_body()}) {
    const Vertices V = b->skin(Pose::identity(b->skeleton()));
    ASSERT_EQ(V.rows(), b->rest().rows());
    EXPECT_LE((V - b->rest()).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(Skinning, TranslationMovesEverything) {
  const Body& b = full_body();
  Pose p = Pose::identity(b.skeleton());
  p.translation = Vec3(1, -2, 3);
  const Vertices V = b.skin(p);
  EXPECT_LE((V.rowwise() - p.translation.transpose() - b.rest()).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Skinning, RotatedForearmMovesOnlyForearmAndHand) {
  const Body& b = full_body();
  const Skeleton& s = b.skeleton();
  const int fore = s.index("lowerarm01.L");
  std::vector<bool> subtree(size_t(s.num_bones()));
  for (int k = 0; k < s.num_bones(); ++k) subtree[size_t(k)] = s.is_descendant(k, fore);
  Pose p = Pose::identity(s);
  p.rotations[size_t(fore)] = euler_matrix(Vec3(-60 * kDeg, 20 * kDeg, 0));  // flex + twist
  const Vertices V = b.skin(p);
  const Vec3 elbow = s.bone(fore).head;
  int moved = 0, pure = 0;
  for (int v = 0; v < b.num_vertices(); ++v) {
    const double w = b.weights().weight_on(v, subtree);
    const double d = (V.row(v) - b.rest().row(v)).norm();
    if (w == 0) {
      ASSERT_LE(d, 1e-12) << "vertex " << v << " without forearm/hand weight moved";
    } else if (w > 0.2) {
      EXPECT_GT(d, 1e-3) << "vertex " << v;
      ++moved;
    }
    if (std::abs(w - 1) < 1e-12) {  // purely forearm/hand: rigid motion about the elbow
      ++pure;
      EXPECT_NEAR((V.row(v).transpose() - elbow).norm(),
                  (b.rest().row(v).transpose() - elbow).norm(), 1e-9);
    }
  }
  EXPECT_GT(moved, 500);
  EXPECT_GT(pure, 500);
}

TEST(Skinning, MirroredPoseGivesMirroredMesh) {
  // The rest frames are mirror images (B_R = M B_L diag(-1, 1, 1)), so a pose and its mirror
  // (left <-> right, Euler (x, y, z) -> (x, -y, -z)) skin to mirror-image meshes.
  const Body& b = full_body();
  const Skeleton& s = b.skeleton();
  const std::vector<int> mirror = test::mirror_map(b.rest());
  ASSERT_EQ(mirror.size(), size_t(b.num_vertices()));
  const PoseSample ps = b.sample_pose(3, 11);
  Pose q = Pose::identity(s);
  for (int k = 0; k < s.num_bones(); ++k) {
    std::string n = s.bone(k).name;
    if (n.size() > 2 && n[n.size() - 2] == '.') n.back() = n.back() == 'L' ? 'R' : 'L';
    const Vec3 e = ps.euler[size_t(k)];
    q.rotations[size_t(s.index(n))] = euler_matrix(Vec3(e.x(), -e.y(), -e.z()));
  }
  const Vertices A = b.skin(ps.pose), B = b.skin(q);
  double worst = 0;
  for (int v = 0; v < b.num_vertices(); ++v) {
    const Vec3 a = A.row(v), m = B.row(mirror[size_t(v)]);
    worst = std::max(worst, (a - Vec3(-m.x(), m.y(), m.z())).norm());
  }
  EXPECT_LT(worst, 1e-9);
}

TEST(Skinning, EulerConventions) {
  const Vec3 e(0.3, -0.7, 1.1);
  const Eigen::Matrix3d R = euler_matrix(e);
  const Eigen::Matrix3d expect = Eigen::AngleAxisd(e.z(), Vec3::UnitZ()).toRotationMatrix() *
                                 Eigen::AngleAxisd(e.x(), Vec3::UnitX()).toRotationMatrix() *
                                 Eigen::AngleAxisd(e.y(), Vec3::UnitY()).toRotationMatrix();
  EXPECT_LT((R - expect).norm(), 1e-15);
  EXPECT_LT((euler_angles(R) - e).norm(), 1e-12);
  EXPECT_EQ(euler_matrix(Vec3::Zero()), Eigen::Matrix3d::Identity());
  EXPECT_LT((axis_angle(Vec3(0, 0, 2), 0.5) -
             Eigen::AngleAxisd(0.5, Vec3::UnitZ()).toRotationMatrix()).norm(), 1e-15);
}

TEST(Skinning, WrongPoseSizeThrows) {
  const Body& b = full_body();
  EXPECT_THROW(b.skin(Pose::identity(3)), InvalidArgument);
}

TEST(Skinning, Speed) {
  const Body& b = full_body();
  const Pose p = b.sample_pose(1, 0).pose;
  Vertices V;
  double best = 1e9;
  for (int r = 0; r < 20; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    b.skin(p, V);
    best = std::min(best, std::chrono::duration<double, std::milli>(
                              std::chrono::steady_clock::now() - t0).count());
  }
  std::printf("skinning %d vertices: %.3f ms (best of 20)\n", b.num_vertices(), best);
  RecordProperty("skin_ms", std::to_string(best));
}

}  // namespace
}  // namespace lcol
