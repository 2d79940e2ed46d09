#include "body/sampler.h"

#include <algorithm>
#include <random>

#include "body/util.h"
#include "mesh/errors.h"

namespace lcol {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// Uniform numbers from the raw engine output (portable: no std:: distributions).
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : e_(seed) {}
  double u01() { return double(e_() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * u01(); }
  bool chance(double p) { return u01() < p; }
  int below(int n) { return std::min(n - 1, int(u01() * n)); }

 private:
  std::mt19937_64 e_;
};

bool starts_with(const std::string& s, const char* p) { return s.rfind(p, 0) == 0; }
bool is_left(const std::string& s) { return s.size() > 2 && s.compare(s.size() - 2, 2, ".L") == 0; }

}  // namespace

const char* pose_kind_name(PoseKind k) {
  switch (k) {
    case PoseKind::Free: return "free";
    case PoseKind::ArmIntoTorso: return "arm-into-torso";
    case PoseKind::CrossedArms: return "crossed-arms";
    case PoseKind::CrossedLegs: return "crossed-legs";
    case PoseKind::PressedLegs: return "pressed-legs";
    case PoseKind::BentOver: return "bent-over";
    case PoseKind::DeepKnee: return "deep-knee";
  }
  return "?";
}

PoseSampler::PoseSampler(const Skeleton& s, JointLimits limits, std::uint64_t seed,
                         SamplerOptions options)
    : num_bones_(s.num_bones()), limits_(std::move(limits)), seed_(seed), options_(options) {
  if (int(limits_.bones.size()) != s.num_bones())
    throw InvalidArgument("joint limits for " + std::to_string(limits_.bones.size()) +
                          " bones, skeleton has " + std::to_string(s.num_bones()));
  region_.assign(size_t(s.num_bones()), 0);
  for (int b = 0; b < s.num_bones(); ++b) {
    const JointLimit& l = limits_.bones[size_t(b)];
    for (const AngleRange& r : l.axis)
      if (!(r.lo <= 0 && r.hi >= 0))
        throw InvalidArgument("joint limit of bone '" + s.bone(b).name +
                              "' does not contain the rest pose");
    if (l.fixed()) continue;
    const std::string& n = s.bone(b).name;
    const bool left = is_left(n);
    if (starts_with(n, "finger") || starts_with(n, "metacarpal"))
      region_[size_t(b)] = 6;
    else if (starts_with(n, "spine") || starts_with(n, "neck") || n == "head")
      region_[size_t(b)] = 1;
    else if (starts_with(n, "clavicle") || starts_with(n, "shoulder") ||
             starts_with(n, "upperarm") || starts_with(n, "lowerarm") || starts_with(n, "wrist"))
      region_[size_t(b)] = left ? 2 : 3;
    else
      region_[size_t(b)] = left ? 4 : 5;  // legs and anything else sided
  }
  const char* spines[5] = {"spine05", "spine04", "spine03", "spine02", "spine01"};
  for (int k = 0; k < 5; ++k) spine_[k] = s.index(spines[k]);
  for (int side = 0; side < 2; ++side) {
    const std::string suf = side == 0 ? ".L" : ".R";
    clavicle_[side] = s.index("clavicle" + suf);
    upperarm_[side] = s.index("upperarm01" + suf);
    lowerarm_[side] = s.index("lowerarm01" + suf);
    upperleg_[side] = s.index("upperleg01" + suf);
    lowerleg_[side] = s.index("lowerleg01" + suf);
  }
}

PoseSample PoseSampler::sample(std::uint64_t index) const {
  Rng rng(detail::splitmix64(detail::splitmix64(seed_) + index));
  PoseSample out;
  out.euler.assign(size_t(num_bones_), Vec3::Zero());
  const bool templ = rng.chance(options_.template_probability);
  if (templ) out.kind = PoseKind(1 + rng.below(6));

  // Free angles for every movable bone (templates overwrite some of them below).
  double scale[7];
  scale[0] = 0;
  for (int r = 1; r <= 5; ++r) scale[r] = (templ ? options_.template_noise : options_.free_scale) * rng.u01();
  scale[6] = options_.finger_scale;
  for (int b = 0; b < num_bones_; ++b) {
    const int r = region_[size_t(b)];
    if (r == 0) continue;
    const JointLimit& l = limits_.bones[size_t(b)];
    for (int k = 0; k < 3; ++k) {
      const AngleRange& a = l.axis[size_t(k)];
      const double u = rng.uniform(a.lo, a.hi);  // drawn even for fixed axes: stable stream
      out.euler[size_t(b)][k] = scale[r] * u;
    }
  }

  // Mirror sign for the right side: x kept, y and z negated (limits.h).
  auto set = [&](int bone, int side, int axis, double lo_deg, double hi_deg) {
    double v = rng.uniform(lo_deg, hi_deg) * kDeg;
    if (side == 1 && axis != 0) v = -v;
    out.euler[size_t(bone)][axis] = v;
  };
  const int side = rng.below(2);  // the template's main side (0 left, 1 right)
  const int other = 1 - side;
  switch (out.kind) {
    case PoseKind::Free: break;
    case PoseKind::ArmIntoTorso: {
      const int n = rng.chance(0.3) ? 2 : 1;  // sometimes both arms
      for (int i = 0; i < n; ++i) {
        const int sd = i == 0 ? side : other;
        set(upperarm_[sd], sd, 2, 15, 75);    // adduction towards and past the body side
        set(upperarm_[sd], sd, 0, -25, 15);   // a little forward or back
        set(lowerarm_[sd], sd, 0, -60, 10);   // elbow anywhere from bent to straight
      }
      break;
    }
    case PoseKind::CrossedArms:
      for (int sd = 0; sd < 2; ++sd) {
        set(upperarm_[sd], sd, 0, -90, -50);  // flexed forward
        set(upperarm_[sd], sd, 2, 30, 70);    // adducted across the chest
        set(lowerarm_[sd], sd, 0, -104, -60); // elbow bent
        set(clavicle_[sd], sd, 0, -15, 0);    // shoulders protracted
      }
      break;
    case PoseKind::CrossedLegs:
      set(upperleg_[side], side, 0, 10, 60);    // hip flexed
      set(upperleg_[side], side, 2, -40, -10);  // adducted towards / across the other leg
      set(upperleg_[other], other, 2, -20, 0);
      set(lowerleg_[side], side, 0, -60, 0);
      break;
    case PoseKind::PressedLegs:
      for (int sd = 0; sd < 2; ++sd) {
        set(upperleg_[sd], sd, 2, -35, -8);   // adduction: thighs pressed together
        set(upperleg_[sd], sd, 0, -10, 30);
        set(lowerleg_[sd], sd, 0, -30, 0);
      }
      break;
    case PoseKind::BentOver: {
      const double f = rng.uniform(0.3, 1.0);  // fraction of the flexion limit
      for (int k = 0; k < 5; ++k) {
        const int b = spine_[k];
        out.euler[size_t(b)][0] = f * limits_.bones[size_t(b)].axis[0].lo;
      }
      for (int sd = 0; sd < 2; ++sd) {
        set(upperleg_[sd], sd, 0, 20, 100);  // hips flexed
        set(lowerleg_[sd], sd, 0, -40, 0);
      }
      break;
    }
    case PoseKind::DeepKnee: {
      const int n = rng.chance(0.5) ? 2 : 1;
      for (int i = 0; i < n; ++i) {
        const int sd = i == 0 ? side : other;
        set(lowerleg_[sd], sd, 0, -140, -50);  // up to calf against thigh
        set(upperleg_[sd], sd, 0, 20, 100);
      }
      break;
    }
  }

  // Clamp to the limits and build the rotations.
  out.pose = Pose::identity(num_bones_);
  for (int b = 0; b < num_bones_; ++b) {
    Vec3& e = out.euler[size_t(b)];
    const JointLimit& l = limits_.bones[size_t(b)];
    for (int k = 0; k < 3; ++k)
      e[k] = std::max(l.axis[size_t(k)].lo, std::min(l.axis[size_t(k)].hi, e[k]));
    if (region_[size_t(b)] != 0) out.pose.rotations[size_t(b)] = euler_matrix(e);
  }
  return out;
}

}  // namespace lcol
