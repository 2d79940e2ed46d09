// Joint rotation limits of the MakeHuman default skeleton.
//
// Limits are per bone and per Euler angle of euler_matrix (skinning.h: R = Rz(z) Rx(x) Ry(y)
// in the bone's rest frame, radians). A bone whose three ranges are [0, 0] stays at rest.
//
// Axis meaning for the left side, from the rest frames of default.mhskel (checked
// numerically by rotating each bone and watching its tail; +x body left, +y up, +z front):
//   spine05..spine01, neck01..03, head: +x extension (bend back), -x flexion (bend forward),
//       +z lateral bend to the left, y axial twist.
//   clavicle.L: +x retraction, -z elevation.  upperarm01.L: -x flexion (arm forward/up),
//       +x extension (back), -z abduction (arm up/out), +z adduction (towards and into the
//       torso; the rest pose is an A-pose with the arm ~38 degrees from the body side),
//       y twist.  lowerarm01.L: -x elbow flexion (the rest elbow is flexed ~46 degrees), +x
//       extension.  upperleg01.L: +x hip flexion (leg forward), -x extension, +z abduction,
//       -z adduction (towards the other leg), y rotation.  lowerleg01.L: -x knee flexion.
//       foot.L: +x dorsiflexion, -x plantar flexion.
// The right side is the mirror image: the rest frames satisfy B_R = M B_L diag(-1, 1, 1)
// (M: x -> -x), so a left pose (x, y, z) mirrors to the right pose (x, -y, -z).
//
// Sources: the anatomical table (anatomical_limits, in limits.cpp) follows the usual adult
// active range-of-motion norms (American Academy of Orthopaedic Surgeons, "Joint Motion:
// Method of Measuring and Recording", 1965; Kapandji, "The Physiology of the Joints"),
// split over the skeleton's chains (five spine bones, three neck bones, shoulder girdle,
// twist bones) and shifted by the rest pose (A-pose arms, flexed elbows). The four shipped
// BVH motions are converted to the same bone-local Euler angles (motion_ranges) and widen
// the table where they go further (derive_joint_limits).
#pragma once
#include <array>
#include <string>
#include <vector>

#include "body/bvh.h"
#include "body/skeleton.h"

namespace lcol {

struct AngleRange {
  double lo = 0, hi = 0;  // radians, lo <= hi
  bool contains(double a, double eps = 1e-12) const { return a >= lo - eps && a <= hi + eps; }
  double width() const { return hi - lo; }
};

struct JointLimit {
  std::array<AngleRange, 3> axis;  // Euler x, y, z of euler_matrix
  bool fixed() const {
    for (const AngleRange& r : axis)
      if (r.lo != 0 || r.hi != 0) return false;
    return true;
  }
};

struct JointLimits {
  std::vector<JointLimit> bones;  // per skeleton bone
  // Bones with a non-fixed limit, in skeleton order.
  std::vector<int> movable() const;
  // True when every Euler angle of `euler[b]` lies within bones[b] (eps in radians).
  bool contains(const std::vector<Vec3>& euler, double eps = 1e-12) const;
};

// Skeleton bone for a joint name of the shipped BVH files, or "" when it has none (helper
// joints "__*", joints that the default skeleton lacks). The default skeleton's own names map
// to themselves when present; the older MakeHuman rig of walk1.bvh and dance1.bvh is mapped by
// the table in limits.cpp (e.g. UpArm_L -> upperarm01.L, Spine3 -> spine01), checked by the
// rest-pose bone directions (bvh_mapping_report).
std::string bvh_to_bone(const std::string& bvh_joint, const Skeleton& skeleton);

// Per bone, the Euler angles (bone-local, as above) seen in the motions, and how many frames
// showed the bone. The BVH world axes are matched to the skeleton's by the rest-pose bone
// directions (the shipped files are Z-up), and each BVH rest bone is aligned with the
// skeleton's rest bone by the minimal rotation between their directions.
struct MotionRanges {
  std::vector<std::array<AngleRange, 3>> range;  // per bone; valid where frames > 0
  std::vector<int> frames;
};
MotionRanges motion_ranges(const Skeleton& skeleton, const std::vector<BvhMotion>& motions);

// For each BVH joint with a counterpart: the angle in degrees between the BVH rest bone
// direction (after the axis change) and the skeleton's. Lines "joint -> bone: angle".
std::vector<std::string> bvh_mapping_report(const Skeleton& skeleton, const BvhMotion& motion);

// The documented anatomical table (every other bone fixed, fingers and toes near rest).
JointLimits anatomical_limits(const Skeleton& skeleton);

// Per bone and axis: the hull of the anatomical range and the motion range widened by
// `margin` radians, clipped to the anatomical range widened by `max_extension` radians.
// Left and right motion ranges are merged (mirrored), so the limits stay symmetric. Bones
// outside the table, axes the table keeps at [0, 0], and the hands (metacarpals, fingers:
// kept near rest on purpose) are not widened.
//
// Why the cap: the shipped motions are 17 frames in all (tpose and benchmark: one frame each
// on the default skeleton; walk1: 14 frames and dance1: 1 frame on the older rig, whose rest
// pose is a T-pose with straight arms and a differently curved spine). Aligning two rest
// poses by bone directions leaves offsets of 10-30 degrees on some bones (neck, spine03,
// shoulder01), and benchmark/dance1 hold a few extreme leg poses (hip abduction ~100 deg);
// the cap keeps such values from dominating the documented table.
JointLimits derive_joint_limits(const Skeleton& skeleton, const std::vector<BvhMotion>& motions,
                                double margin = 10 * 3.14159265358979323846 / 180,
                                double max_extension = 15 * 3.14159265358979323846 / 180);

}  // namespace lcol
