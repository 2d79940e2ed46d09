// Random poses of the MakeHuman skeleton within joint limits.
//
// Pose i of seed S depends only on (S, i): the generator is std::mt19937_64 seeded with
// splitmix64(splitmix64(S) + i), and every random number is derived by hand from the raw
// 64-bit output (uniform in [0, 1) from the top 53 bits), so the sequence is the same on
// every platform and standard library. Only +, *, and the Eigen rotation construction
// (std::sin/std::cos) touch the numbers.
//
// The mix (SamplerOptions): with probability template_probability the pose is one of the
// collision-prone templates below, with noise; otherwise a "free" pose. Free pose: every
// body region (trunk and head, each arm, each leg) gets a scale s ~ U(0, free_scale) and
// every angle of the region is s * U(lo, hi) of its limit, so poses range from the rest pose
// to half the limits. (With free_scale 1 about 86% of free poses self-collide: linear blend
// skinning folds the skin at the groin from ~32 deg of hip flexion, at the elbow from ~32 deg
// of extra flexion, at the knee from ~61 deg; measured with the exact detector.)
// Hands (metacarpals, fingers) always get finger_scale * U(lo, hi) of their (small) limits,
// so that the hands do not collide in most poses. Templates (side chosen at random):
//   ArmIntoTorso  upper arm adducted past the side (+55..+75 deg), pushing into the torso.
//   CrossedArms   both arms flexed forward and adducted across the chest, elbows bent.
//   CrossedLegs   one hip flexed and adducted across the other leg.
//   PressedLegs   both hips adducted: thighs and knees pressed together.
//   BentOver      trunk flexed forward over flexed hips.
//   DeepKnee      knee(s) flexed 110-140 deg (calf against thigh), hips flexed.
// Template angles are drawn in template-specific ranges; all other angles are free with a
// small scale (template_noise). Every angle is finally clamped to its limit, so sampled
// Euler angles always satisfy the limits.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "body/limits.h"
#include "body/skeleton.h"
#include "body/skinning.h"

namespace lcol {

enum class PoseKind { Free, ArmIntoTorso, CrossedArms, CrossedLegs, PressedLegs, BentOver, DeepKnee };
const char* pose_kind_name(PoseKind k);

struct SamplerOptions {
  double template_probability = 0.4;
  double free_scale = 0.5;       // free pose: region scale s ~ U(0, free_scale)
  double template_noise = 0.25;  // scale of the free angles in a template pose
  double finger_scale = 0.3;     // hands: fraction of their limit range
};

struct PoseSample {
  Pose pose;
  std::vector<Vec3> euler;  // per bone, the Euler angles of euler_matrix (radians)
  PoseKind kind = PoseKind::Free;
};

class PoseSampler {
 public:
  // Throws InvalidArgument when limits do not match the skeleton or a range does not
  // contain 0 (the rest pose), or when the skeleton lacks a bone the templates use.
  PoseSampler(const Skeleton& skeleton, JointLimits limits, std::uint64_t seed,
              SamplerOptions options = {});

  PoseSample sample(std::uint64_t index) const;
  Pose operator()(std::uint64_t index) const { return sample(index).pose; }

  std::uint64_t seed() const { return seed_; }
  const JointLimits& limits() const { return limits_; }

 private:
  int num_bones_ = 0;
  JointLimits limits_;
  std::uint64_t seed_ = 0;
  SamplerOptions options_;
  std::vector<int> region_;  // per bone: 0 fixed, 1 trunk, 2 left arm, 3 right arm,
                             // 4 left leg, 5 right leg, 6 hands
  // Bones the templates use (left, right).
  int spine_[5] = {-1, -1, -1, -1, -1};
  int clavicle_[2], upperarm_[2], lowerarm_[2], upperleg_[2], lowerleg_[2];
};

}  // namespace lcol
