// Poses and linear blend skinning.
//
// A Pose holds, per bone of a Skeleton (same order), a rotation R_b expressed in the bone's
// rest frame B_b (skeleton.h) about the bone's head, plus a global translation. Rotations
// compose along the hierarchy: with Q_b = B_b R_b B_b^T (the rotation in world axes) the
// world transform of bone b maps a rest point x to
//     S_b(x) = S_parent(h_b + Q_b (x - h_b))          (S_root's parent = translation)
// so the identity pose gives S_b = identity for every bone (exactly: identity rotations are
// not multiplied at all). Linear blend skinning moves vertex v to sum_k w_vk S_bk(v).
//
// Euler angles (euler_matrix): R = Rz(z) * Rx(x) * Ry(y) in the bone frame, i.e. first a twist
// y about the bone's own axis, then swings x (about the hinge axis) and z. Radians.
#pragma once
#include <vector>

#include "body/skeleton.h"
#include "mesh/mesh.h"

namespace lcol {

struct Pose {
  std::vector<Eigen::Matrix3d> rotations;  // per bone, in the bone's rest frame
  Vec3 translation = Vec3::Zero();         // added to every vertex

  static Pose identity(int num_bones);
  static Pose identity(const Skeleton& s) { return identity(s.num_bones()); }
  int num_bones() const { return static_cast<int>(rotations.size()); }
};

// R = Rz(e.z) * Rx(e.x) * Ry(e.y); exactly the identity for e = 0.
Eigen::Matrix3d euler_matrix(const Vec3& xyz);
// Inverse of euler_matrix: x in [-pi/2, pi/2], y and z in (-pi, pi].
Vec3 euler_angles(const Eigen::Matrix3d& R);
// Rotation of `angle` radians about `axis` (any length > 0).
Eigen::Matrix3d axis_angle(const Vec3& axis, double angle);

// Affine bone transform x -> M x + t.
struct BoneTransform {
  Eigen::Matrix3d M = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
  Vec3 apply(const Vec3& x) const { return M * x + t; }
};

// World transforms S_b of every bone for `pose`. Throws InvalidArgument if the pose has the
// wrong number of bones.
std::vector<BoneTransform> bone_transforms(const Skeleton& skeleton, const Pose& pose);

// Linear blend skinning of one rest mesh. Construction checks shapes; skin() is const and
// thread-safe. 13380 vertices take about 0.1-0.3 ms on one core.
class Skinner {
 public:
  Skinner() = default;
  // rest: #V x 3; weights.num_vertices must be #V and weights.num_bones the skeleton's.
  // Throws InvalidArgument otherwise. The skeleton is copied.
  Skinner(const Skeleton& skeleton, SkinWeights weights, Vertices rest);

  Vertices skin(const Pose& pose) const;
  void skin(const Pose& pose, Vertices& out) const;  // out resized to #V x 3

  const Skeleton& skeleton() const { return skeleton_; }
  const SkinWeights& weights() const { return weights_; }
  const Vertices& rest() const { return rest_; }

 private:
  Skeleton skeleton_;
  SkinWeights weights_;
  Vertices rest_;
};

}  // namespace lcol
