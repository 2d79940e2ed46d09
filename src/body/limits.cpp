// Joint limits: the anatomical table, the BVH joint-name mapping, and the motion ranges.
// See limits.h for the axis conventions.
#include "body/limits.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "body/skinning.h"
#include "mesh/errors.h"

namespace lcol {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// ---------------------------------------------------------------------------------------
// Anatomical table, degrees, LEFT side (the right side is mirrored: x kept, y and z negated).
// Columns: Euler x (lo, hi), y (lo, hi), z (lo, hi) of euler_matrix in the bone frame.
// Adult active ROM norms (AAOS 1965; Kapandji) and how they are split:
//   trunk (thoracolumbar) flexion 80-90, extension 25-30, lateral bend 35, rotation 45:
//     spread over spine05..spine01 (lumbar bones take more flexion).
//   neck flexion 45-50, extension 60-70, lateral bend 45, rotation 80: neck01..03 + head.
//   shoulder girdle elevation ~30, protraction/retraction ~15: clavicle, shoulder01.
//   shoulder flexion 150-180, extension 50-60, abduction 150-180, horizontal adduction ~40,
//     internal/external rotation 70/90: upperarm01 (swing and twist), upperarm02 (twist).
//     Relative to the A-pose rest (arm ~38 deg from the side): abduction -z to -100 (above
//     horizontal), adduction +z to +75 (past the side, i.e. into or across the torso).
//   elbow flexion 145-150 from straight; the rest elbow is flexed ~46, so -x to -104 and +x
//     to +46 (straight) plus 4 of hyperextension; pronation/supination 80/80: split over
//     lowerarm01/lowerarm02 twist (+-40 each).
//   wrist flexion/extension 70-80, radial/ulnar deviation 20/30.
//   fingers and thumbs: small (+-10 / +-5) so that hands stay near rest.
//   hip flexion 120, extension 30, abduction 45, adduction 30 (rest legs are ~8 abducted:
//     -z to -40), internal/external rotation 40/45.
//   knee flexion 135-140; ankle dorsiflexion 20, plantar flexion 45-50, inversion/eversion 20.
// Everything not listed (root, pelvis, face, eyes, tongue, toes) stays at rest.
struct TableRow {
  const char* bone;  // left-side or central name
  double xl, xh, yl, yh, zl, zh;
  bool from_motion = true;  // may the motions widen it? (not for hands: they stay near rest)
};
const TableRow kTable[] = {
    {"spine05", -20, 8, -8, 8, -7, 7},
    {"spine04", -20, 7, -9, 9, -8, 8},
    {"spine03", -18, 6, -10, 10, -8, 8},
    {"spine02", -15, 5, -10, 10, -7, 7},
    {"spine01", -12, 4, -8, 8, -6, 6},
    {"neck01", -12, 18, -20, 20, -12, 12},
    {"neck02", -12, 18, -20, 20, -12, 12},
    {"neck03", -10, 15, -20, 20, -10, 10},
    {"head", -12, 15, -15, 15, -10, 10},
    {"clavicle.L", -15, 15, -10, 10, -25, 10},
    {"shoulder01.L", -10, 10, -5, 5, -15, 10},
    {"upperarm01.L", -150, 50, -50, 50, -100, 75},
    {"upperarm02.L", 0, 0, -30, 30, 0, 0},
    {"lowerarm01.L", -104, 50, -40, 40, 0, 0},
    {"lowerarm02.L", 0, 0, -40, 40, 0, 0},
    {"wrist.L", -70, 70, 0, 0, -25, 25},
    {"metacarpal1.L", -5, 5, 0, 0, -3, 3, false},
    {"metacarpal2.L", -5, 5, 0, 0, -3, 3, false},
    {"metacarpal3.L", -5, 5, 0, 0, -3, 3, false},
    {"metacarpal4.L", -5, 5, 0, 0, -3, 3, false},
    {"finger1-1.L", -10, 10, 0, 0, -5, 5, false},
    {"finger1-2.L", -10, 10, 0, 0, 0, 0, false},
    {"finger1-3.L", -10, 10, 0, 0, 0, 0, false},
    {"finger2-1.L", -10, 10, 0, 0, -5, 5, false},
    {"finger2-2.L", -10, 10, 0, 0, 0, 0, false},
    {"finger2-3.L", -10, 10, 0, 0, 0, 0, false},
    {"finger3-1.L", -10, 10, 0, 0, -5, 5, false},
    {"finger3-2.L", -10, 10, 0, 0, 0, 0, false},
    {"finger3-3.L", -10, 10, 0, 0, 0, 0, false},
    {"finger4-1.L", -10, 10, 0, 0, -5, 5, false},
    {"finger4-2.L", -10, 10, 0, 0, 0, 0, false},
    {"finger4-3.L", -10, 10, 0, 0, 0, 0, false},
    {"finger5-1.L", -10, 10, 0, 0, -5, 5, false},
    {"finger5-2.L", -10, 10, 0, 0, 0, 0, false},
    {"finger5-3.L", -10, 10, 0, 0, 0, 0, false},
    {"upperleg01.L", -30, 120, -40, 45, -40, 45},
    {"upperleg02.L", 0, 0, -15, 15, 0, 0},
    {"lowerleg01.L", -140, 4, -10, 10, 0, 0},
    {"foot.L", -45, 20, -10, 10, -20, 20},
};

// Older MakeHuman rig used by walk1.bvh and dance1.bvh (Z-up, T-pose rest). Matched to the
// default skeleton by joint heights above the ankle and by bone directions (the spine of the
// old rig has three bones: Spine1 ~ spine03, Spine2 ~ spine02, Spine3 ~ spine01). Joints not
// listed (Hips and the "__" offset joints, Toe, Tongue, Eye) have no counterpart; their
// rotations still reach the mapped children through the world rotations.
const std::pair<const char*, const char*> kOldRig[] = {
    {"Root", "root"},          {"Spine1", "spine03"},      {"Spine2", "spine02"},
    {"Spine3", "spine01"},     {"Neck", "neck01"},         {"Head", "head"},
    {"Jaw", "jaw"},            {"Clavicle_*", "clavicle.*"}, {"UpArm_*", "upperarm01.*"},
    {"LoArm_*", "lowerarm01.*"}, {"Hand_*", "wrist.*"},    {"Thumb1_*", "finger1-1.*"},
    {"Thumb2_*", "finger1-2.*"}, {"Thumb3_*", "finger1-3.*"}, {"Index1_*", "finger2-1.*"},
    {"Index2_*", "finger2-2.*"}, {"Index3_*", "finger2-3.*"}, {"Middle1_*", "finger3-1.*"},
    {"Middle2_*", "finger3-2.*"}, {"Middle3_*", "finger3-3.*"}, {"Ring1_*", "finger4-1.*"},
    {"Ring2_*", "finger4-2.*"}, {"Ring3_*", "finger4-3.*"}, {"Pinky1_*", "finger5-1.*"},
    {"Pinky2_*", "finger5-2.*"}, {"Pinky3_*", "finger5-3.*"}, {"UpLeg_*", "upperleg01.*"},
    {"LoLeg_*", "lowerleg01.*"}, {"Foot_*", "foot.*"},
};

std::string mirror_name(const std::string& n) {
  if (n.size() > 2 && n.compare(n.size() - 2, 2, ".L") == 0) return n.substr(0, n.size() - 2) + ".R";
  return "";
}

// BVH axes -> skeleton axes candidates: Y-up (identity) and Z-up with -y front (Blender).
std::vector<Eigen::Matrix3d> axis_candidates() {
  Eigen::Matrix3d yup = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d zup;
  zup << 1, 0, 0,  //
      0, 0, 1,     //
      0, -1, 0;    // ours = (x, z, -y)
  return {yup, zup};
}

struct Alignment {
  std::vector<int> bone_of;      // per BVH joint, skeleton bone or -1
  Eigen::Matrix3d C;             // BVH world axes -> skeleton world axes
  std::vector<Eigen::Matrix3d> delta;  // per skeleton bone: our rest dir -> C * BVH rest dir
  std::vector<double> angle_deg;       // per BVH joint, -1 when not compared
};

Alignment align(const Skeleton& s, const BvhMotion& m) {
  Alignment a;
  const size_t nj = m.joints.size();
  a.bone_of.assign(nj, -1);
  for (size_t j = 0; j < nj; ++j) {
    const std::string n = bvh_to_bone(m.joints[j].name, s);
    a.bone_of[j] = n.empty() ? -1 : s.find(n);
  }
  // Each BVH joint's descendants (joint indices increase along chains).
  std::vector<Vec3> P = m.rest_positions();
  std::vector<int> parent(nj);
  for (size_t j = 0; j < nj; ++j) parent[j] = m.joints[j].parent;
  auto bvh_descends = [&](int c, int j) {
    for (int x = parent[size_t(c)]; x >= 0; x = parent[size_t(x)])
      if (x == j) return true;
    return false;
  };
  std::vector<Vec3> d_ours(nj, Vec3::Zero()), d_bvh(nj, Vec3::Zero());
  for (size_t j = 0; j < nj; ++j) {
    const int b = a.bone_of[j];
    if (b < 0) continue;
    const Bone& B = s.bone(b);
    double best = 1e300;
    for (size_t c = j + 1; c < nj; ++c) {
      const int bc = a.bone_of[c];
      if (bc < 0 || bc == b || !bvh_descends(int(c), int(j)) || !s.is_descendant(bc, b)) continue;
      const double dist = (s.bone(bc).head - B.tail).norm();
      if (dist < best) {
        best = dist;
        d_ours[j] = s.bone(bc).head - B.head;
        d_bvh[j] = P[c] - P[j];
      }
    }
    if (best == 1e300 && m.joints[j].has_end_site) {
      d_ours[j] = B.tail - B.head;
      d_bvh[j] = m.joints[j].end_offset;
    }
  }
  double best_score = -1e300;
  for (const Eigen::Matrix3d& C : axis_candidates()) {
    double score = 0;
    for (size_t j = 0; j < nj; ++j)
      if (d_ours[j].norm() > 0 && d_bvh[j].norm() > 0)
        score += d_ours[j].normalized().dot((C * d_bvh[j]).normalized());
    if (score > best_score) {
      best_score = score;
      a.C = C;
    }
  }
  a.delta.assign(size_t(s.num_bones()), Eigen::Matrix3d::Identity());
  a.angle_deg.assign(nj, -1);
  for (size_t j = 0; j < nj; ++j) {
    const int b = a.bone_of[j];
    if (b < 0 || d_ours[j].norm() == 0 || d_bvh[j].norm() == 0) continue;
    const Vec3 u = d_ours[j].normalized(), v = (a.C * d_bvh[j]).normalized();
    const Vec3 axis = u.cross(v);
    const double sn = axis.norm(), cs = u.dot(v);
    if (sn > 1e-12) a.delta[size_t(b)] = axis_angle(axis, std::atan2(sn, cs));  // minimal rotation
    a.angle_deg[j] = std::acos(std::max(-1.0, std::min(1.0, u.dot(v)))) / kDeg;
  }
  return a;
}

}  // namespace

std::vector<int> JointLimits::movable() const {
  std::vector<int> out;
  for (size_t b = 0; b < bones.size(); ++b)
    if (!bones[b].fixed()) out.push_back(int(b));
  return out;
}

bool JointLimits::contains(const std::vector<Vec3>& euler, double eps) const {
  if (euler.size() != bones.size()) return false;
  for (size_t b = 0; b < bones.size(); ++b)
    for (int k = 0; k < 3; ++k)
      if (!bones[b].axis[size_t(k)].contains(euler[b][k], eps)) return false;
  return true;
}

std::string bvh_to_bone(const std::string& name, const Skeleton& s) {
  if (name.rfind("__", 0) == 0) return "";
  if (s.find(name) >= 0) return name;
  for (const auto& [from, to] : kOldRig) {
    const std::string f = from, t = to;
    if (f.back() == '*') {
      const std::string stem = f.substr(0, f.size() - 1);  // e.g. "UpArm_"
      if (name.size() == stem.size() + 1 && name.compare(0, stem.size(), stem) == 0 &&
          (name.back() == 'L' || name.back() == 'R')) {
        std::string bone = t.substr(0, t.size() - 1) + name.back();
        return s.find(bone) >= 0 ? bone : "";
      }
    } else if (name == f) {
      return s.find(t) >= 0 ? t : "";
    }
  }
  return "";
}

std::vector<std::string> bvh_mapping_report(const Skeleton& s, const BvhMotion& m) {
  const Alignment a = align(s, m);
  std::vector<std::string> out;
  for (size_t j = 0; j < m.joints.size(); ++j) {
    if (a.bone_of[j] < 0) continue;
    char buf[256];
    std::snprintf(buf, sizeof buf, "%s -> %s: %.1f deg", m.joints[j].name.c_str(),
                  s.bone(a.bone_of[j]).name.c_str(), a.angle_deg[j]);
    out.push_back(buf);
  }
  return out;
}

MotionRanges motion_ranges(const Skeleton& s, const std::vector<BvhMotion>& motions) {
  const size_t nb = size_t(s.num_bones());
  MotionRanges r;
  r.range.assign(nb, {});
  r.frames.assign(nb, 0);
  for (const BvhMotion& m : motions) {
    const Alignment a = align(s, m);
    std::vector<int> joint_of(nb, -1);
    for (size_t j = 0; j < m.joints.size(); ++j)
      if (a.bone_of[j] >= 0) joint_of[size_t(a.bone_of[j])] = int(j);
    std::vector<Eigen::Matrix3d> G(nb);
    for (int f = 0; f < m.num_frames; ++f) {
      const std::vector<Eigen::Matrix3d> W = m.world_rotations(f);
      for (size_t b = 0; b < nb; ++b) {
        const int p = s.bone(int(b)).parent;
        const Eigen::Matrix3d Gp = p >= 0 ? G[size_t(p)] : Eigen::Matrix3d::Identity();
        const int j = joint_of[b];
        // The root keeps no rest alignment: its rotation is the global orientation.
        G[b] = j < 0    ? Gp
               : p < 0 ? Eigen::Matrix3d(a.C * W[size_t(j)] * a.C.transpose())
                       : Eigen::Matrix3d(a.C * W[size_t(j)] * a.C.transpose() * a.delta[b]);
        if (j < 0 || p < 0) continue;  // the root's rotation is the global orientation
        const Eigen::Matrix3d& B = s.bone(int(b)).frame;
        const Vec3 e = euler_angles(B.transpose() * (Gp.transpose() * G[b]) * B);
        for (int k = 0; k < 3; ++k) {
          AngleRange& ar = r.range[b][size_t(k)];
          if (r.frames[b] == 0) ar.lo = ar.hi = e[k];
          ar.lo = std::min(ar.lo, e[k]);
          ar.hi = std::max(ar.hi, e[k]);
        }
        ++r.frames[b];
      }
    }
  }
  return r;
}

JointLimits anatomical_limits(const Skeleton& s) {
  JointLimits L;
  L.bones.assign(size_t(s.num_bones()), {});
  for (const TableRow& t : kTable) {
    const std::array<AngleRange, 3> left = {AngleRange{t.xl * kDeg, t.xh * kDeg},
                                            AngleRange{t.yl * kDeg, t.yh * kDeg},
                                            AngleRange{t.zl * kDeg, t.zh * kDeg}};
    const int b = s.find(t.bone);
    if (b >= 0) L.bones[size_t(b)].axis = left;
    const std::string r = mirror_name(t.bone);
    const int br = r.empty() ? -1 : s.find(r);
    if (br >= 0) {
      L.bones[size_t(br)].axis = {left[0], AngleRange{-left[1].hi, -left[1].lo},
                                  AngleRange{-left[2].hi, -left[2].lo}};
    }
  }
  return L;
}

JointLimits derive_joint_limits(const Skeleton& s, const std::vector<BvhMotion>& motions,
                                double margin, double max_extension) {
  JointLimits L = anatomical_limits(s);
  std::vector<bool> widen(L.bones.size(), false);
  for (const TableRow& t : kTable) {
    for (const std::string& n : {std::string(t.bone), mirror_name(t.bone)}) {
      const int b = n.empty() ? -1 : s.find(n);
      if (b >= 0) widen[size_t(b)] = t.from_motion;
    }
  }
  MotionRanges mr = motion_ranges(s, motions);
  // Left and right sides get the same (mirrored) limits: each side's motion range is the
  // union of its own and the mirror image of the other side's.
  auto mirror = [](const std::array<AngleRange, 3>& x) {
    return std::array<AngleRange, 3>{x[0], AngleRange{-x[1].hi, -x[1].lo},
                                     AngleRange{-x[2].hi, -x[2].lo}};
  };
  for (int b = 0; b < s.num_bones(); ++b) {
    const std::string& name = s.bone(b).name;
    const bool sided = name.size() > 2 && name[name.size() - 2] == '.' &&
                       (name.back() == 'L' || name.back() == 'R');
    if (!sided && mr.frames[size_t(b)] > 0) {  // a central bone is its own mirror image
      const std::array<AngleRange, 3> m = mirror(mr.range[size_t(b)]);
      for (size_t k = 0; k < 3; ++k)
        mr.range[size_t(b)][k] = AngleRange{std::min(mr.range[size_t(b)][k].lo, m[k].lo),
                                            std::max(mr.range[size_t(b)][k].hi, m[k].hi)};
    }
    const std::string r = mirror_name(name);
    const int br = r.empty() ? -1 : s.find(r);
    if (br < 0) continue;
    std::array<AngleRange, 3> left = mr.range[size_t(b)], right = mr.range[size_t(br)];
    const int fl = mr.frames[size_t(b)], fr = mr.frames[size_t(br)];
    if (fl == 0 && fr == 0) continue;
    std::array<AngleRange, 3> u = fl > 0 ? left : mirror(right);
    if (fl > 0 && fr > 0) {
      const std::array<AngleRange, 3> mr_ = mirror(right);
      for (size_t k = 0; k < 3; ++k)
        u[k] = AngleRange{std::min(u[k].lo, mr_[k].lo), std::max(u[k].hi, mr_[k].hi)};
    }
    mr.range[size_t(b)] = u;
    mr.range[size_t(br)] = mirror(u);
    mr.frames[size_t(b)] = mr.frames[size_t(br)] = fl + fr;
  }
  for (size_t b = 0; b < L.bones.size(); ++b) {
    if (mr.frames[b] == 0 || !widen[b]) continue;
    for (size_t k = 0; k < 3; ++k) {
      AngleRange& a = L.bones[b].axis[k];
      if (a.width() == 0) continue;  // an axis the table keeps fixed stays fixed
      const AngleRange& m = mr.range[b][k];
      const double lo = std::max(a.lo - max_extension, std::min(a.lo, m.lo - margin));
      const double hi = std::min(a.hi + max_extension, std::max(a.hi, m.hi + margin));
      a.lo = lo;
      a.hi = hi;
    }
  }
  return L;
}

}  // namespace lcol
