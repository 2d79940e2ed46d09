#include "body/skinning.h"

#include <cmath>

#include "mesh/errors.h"

namespace lcol {

Pose Pose::identity(int num_bones) {
  Pose p;
  p.rotations.assign(size_t(std::max(num_bones, 0)), Eigen::Matrix3d::Identity());
  return p;
}

Eigen::Matrix3d euler_matrix(const Vec3& e) {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  if (e.z() != 0) R = Eigen::AngleAxisd(e.z(), Vec3::UnitZ()).toRotationMatrix();
  if (e.x() != 0) R = R * Eigen::AngleAxisd(e.x(), Vec3::UnitX()).toRotationMatrix();
  if (e.y() != 0) R = R * Eigen::AngleAxisd(e.y(), Vec3::UnitY()).toRotationMatrix();
  return R;
}

Vec3 euler_angles(const Eigen::Matrix3d& R) {
  // R = Rz(c) Rx(a) Ry(b): R(2,1) = sin a, R(2,0) = -cos a sin b, R(2,2) = cos a cos b,
  // R(0,1) = -sin c cos a, R(1,1) = cos c cos a.
  const double sa = std::max(-1.0, std::min(1.0, R(2, 1)));
  const double a = std::asin(sa);
  double b, c;
  if (std::abs(sa) < 1 - 1e-12) {
    b = std::atan2(-R(2, 0), R(2, 2));
    c = std::atan2(-R(0, 1), R(1, 1));
  } else {  // gimbal lock: put everything into c
    b = 0;
    c = std::atan2(R(1, 0), R(0, 0));
  }
  return Vec3(a, b, c);
}

Eigen::Matrix3d axis_angle(const Vec3& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

std::vector<BoneTransform> bone_transforms(const Skeleton& skeleton, const Pose& pose) {
  if (pose.num_bones() != skeleton.num_bones())
    throw InvalidArgument("pose has " + std::to_string(pose.num_bones()) +
                          " bone rotations, the skeleton " +
                          std::to_string(skeleton.num_bones()) + " bones");
  std::vector<BoneTransform> S(size_t(skeleton.num_bones()));
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  for (int b = 0; b < skeleton.num_bones(); ++b) {
    const Bone& bone = skeleton.bone(b);
    const Eigen::Matrix3d& R = pose.rotations[size_t(b)];
    BoneTransform parent;
    if (bone.parent >= 0)
      parent = S[size_t(bone.parent)];
    else
      parent.t = pose.translation;
    BoneTransform& s = S[size_t(b)];
    if (R == I) {
      s = parent;
    } else {
      const Eigen::Matrix3d Q = bone.frame * R * bone.frame.transpose();
      // S_b(x) = P(h + Q (x - h)) = P.M Q x + P.M (h - Q h) + P.t
      s.M = parent.M * Q;
      s.t = parent.M * (bone.head - Q * bone.head) + parent.t;
    }
  }
  return S;
}

Skinner::Skinner(const Skeleton& skeleton, SkinWeights weights, Vertices rest)
    : skeleton_(skeleton), weights_(std::move(weights)), rest_(std::move(rest)) {
  if (weights_.num_vertices != rest_.rows())
    throw InvalidArgument("skin weights for " + std::to_string(weights_.num_vertices) +
                          " vertices, rest mesh has " + std::to_string(rest_.rows()));
  if (weights_.num_bones != skeleton_.num_bones())
    throw InvalidArgument("skin weights for " + std::to_string(weights_.num_bones) +
                          " bones, skeleton has " + std::to_string(skeleton_.num_bones()));
  if (weights_.offset.size() != size_t(rest_.rows()) + 1)
    throw InvalidArgument("skin weights: offset array of the wrong length");
}

Vertices Skinner::skin(const Pose& pose) const {
  Vertices out;
  skin(pose, out);
  return out;
}

void Skinner::skin(const Pose& pose, Vertices& out) const {
  const std::vector<BoneTransform> S = bone_transforms(skeleton_, pose);
  // Flat 3x4 row-major copies for the inner loop.
  std::vector<double> T(S.size() * 12);
  for (size_t b = 0; b < S.size(); ++b)
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) T[b * 12 + size_t(r) * 4 + size_t(c)] = S[b].M(r, c);
      T[b * 12 + size_t(r) * 4 + 3] = S[b].t(r);
    }
  const Eigen::Index n = rest_.rows();
  out.resize(n, 3);
  const double* P = rest_.data();
  double* O = out.data();
  const int* off = weights_.offset.data();
  const int* bi = weights_.bone.data();
  const double* wi = weights_.weight.data();
  for (Eigen::Index v = 0; v < n; ++v) {
    double m[12] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (int k = off[v]; k < off[v + 1]; ++k) {
      const double* t = &T[size_t(bi[k]) * 12];
      const double w = wi[k];
      for (int q = 0; q < 12; ++q) m[q] += w * t[q];
    }
    const double x = P[3 * v], y = P[3 * v + 1], z = P[3 * v + 2];
    O[3 * v] = m[0] * x + m[1] * y + m[2] * z + m[3];
    O[3 * v + 1] = m[4] * x + m[5] * y + m[6] * z + m[7];
    O[3 * v + 2] = m[8] * x + m[9] * y + m[10] * z + m[11];
  }
}

}  // namespace lcol
