// BVH reader, the joint-name mapping and the joint limits.
#include <gtest/gtest.h>

#include <cmath>

#include "body/bvh.h"
#include "body/limits.h"
#include "body_fixture.h"
#include "mesh/errors.h"

namespace lcol {
namespace {

using test::asset;
using test::full_body;
using test::temp_file;

constexpr double kDeg = 3.14159265358979323846 / 180;

TEST(Bvh, ShippedMotions) {
  struct Expect {
    const char* file;
    int frames, channels, joints;
  };
  for (const Expect& e : {Expect{"tpose.bvh", 1, 951, 173}, Expect{"benchmark.bvh", 1, 891, 163},
                          Expect{"walk1.bvh", 14, 228, 75}, Expect{"dance1.bvh", 1, 228, 75}}) {
    const BvhMotion m = read_bvh(asset(e.file));
    EXPECT_EQ(m.num_frames, e.frames) << e.file;
    EXPECT_EQ(m.num_channels, e.channels) << e.file;
    EXPECT_EQ(int(m.joints.size()), e.joints) << e.file;
    EXPECT_EQ(m.values.size(), size_t(e.frames) * size_t(e.channels));
    EXPECT_NEAR(m.frame_time, 0.041667, 1e-9);
    EXPECT_EQ(m.joints[0].parent, -1);
    EXPECT_EQ(m.joints[0].channels.size(), 6u);
    int sum = 0;
    for (const BvhJoint& j : m.joints) {
      EXPECT_EQ(j.first_channel, sum);
      sum += int(j.channels.size());
    }
    EXPECT_EQ(sum, m.num_channels);
  }
  // Channel order per joint: dance1 lists Z Y X, walk1 X Y Z.
  const BvhMotion d = read_bvh(asset("dance1.bvh"));
  EXPECT_EQ(d.joints[1].channels[0], BvhChannel::Zrotation);
  EXPECT_EQ(d.joints[1].channels[2], BvhChannel::Xrotation);
  const BvhMotion w = read_bvh(asset("walk1.bvh"));
  EXPECT_EQ(w.joints[1].name, "Spine1");
  EXPECT_EQ(w.joints[1].channels[0], BvhChannel::Xrotation);
}

const char* kTiny = R"(HIERARCHY
ROOT hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT knee
  {
    OFFSET 0 -1 0
    CHANNELS 3 Yrotation Xrotation Zrotation
    End Site
    {
      OFFSET 0 -1 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.5
1 2 3 30 40 50 0 0 0
0 0 0 0 0 0 10 20 30
)";

TEST(Bvh, RotationOrderFollowsTheChannels) {
  const BvhMotion m = read_bvh(temp_file("tiny.bvh", kTiny));
  ASSERT_EQ(m.joints.size(), 2u);
  EXPECT_TRUE(m.joints[1].has_end_site);
  EXPECT_EQ(m.joints[1].end_offset, Vec3(0, -1, 0));
  auto R = [](const Vec3& axis, double deg) {
    return Eigen::AngleAxisd(deg * kDeg, axis).toRotationMatrix();
  };
  const Eigen::Matrix3d r0 = R(Vec3::UnitZ(), 30) * R(Vec3::UnitX(), 40) * R(Vec3::UnitY(), 50);
  EXPECT_LT((m.local_rotation(0, 0) - r0).norm(), 1e-12);
  const Eigen::Matrix3d r1 = R(Vec3::UnitY(), 10) * R(Vec3::UnitX(), 20) * R(Vec3::UnitZ(), 30);
  EXPECT_LT((m.local_rotation(1, 1) - r1).norm(), 1e-12);
  EXPECT_LT((m.world_rotations(0)[1] - r0).norm(), 1e-12);  // knee at rest in frame 0
  EXPECT_EQ(m.rest_positions()[1], Vec3(0, -1, 0));
}

TEST(Bvh, MalformedFilesThrowParseErrorWithLine) {
  const std::string good = kTiny;
  auto with = [&](const std::string& from, const std::string& to) {
    std::string s = good;
    const size_t p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    return s.replace(p, from.size(), to);
  };
  struct Case {
    std::string name, text;
    std::int64_t line;  // 0: any
  };
  const std::vector<Case> cases = {
      {"empty.bvh", "", 1},
      {"nohier.bvh", "HIERARCH\n", 1},
      {"channel.bvh", with("Yrotation Xrotation Zrotation", "Yrotation Xrot Zrotation"), 9},
      {"count.bvh", with("CHANNELS 3", "CHANNELS 7"), 9},
      {"brace.bvh", with("  }\n}\nMOTION", "  }\nMOTION"), 0},
      {"frames.bvh", with("Frames: 2", "Frames: 3"), 0},
      {"fewer.bvh", with("0 0 0 0 0 0 10 20 30", "0 0 0 0 0 0 10 20"), 20},
      {"more.bvh", with("0 0 0 0 0 0 10 20 30", "0 0 0 0 0 0 10 20 30 40"), 20},
      {"nan.bvh", with("10 20 30", "10 nan 30"), 20},
      {"word.bvh", with("10 20 30", "10 x 30"), 20},
      {"offset.bvh", with("OFFSET 0 -1 0\n    CHANNELS", "OFFSET 0 -1\n    CHANNELS"), 9},
      {"keyword.bvh", with("JOINT knee", "JOINTX knee"), 6},
      {"frametime.bvh", with("Frame Time: 0.5", "Frame Tim: 0.5"), 0},
      {"motion.bvh", good.substr(0, good.find("MOTION")), 0},
  };
  for (const Case& c : cases) {
    try {
      read_bvh(temp_file(c.name, c.text));
      ADD_FAILURE() << c.name << ": no exception";
    } catch (const ParseError& e) {
      if (c.line > 0) {
        EXPECT_EQ(e.line(), c.line) << c.name << ": " << e.what();
      }
    } catch (const std::exception& e) {
      ADD_FAILURE() << c.name << ": wrong exception " << e.what();
    }
  }
  EXPECT_THROW(read_bvh("/nonexistent.bvh"), IoError);
}

TEST(Bvh, JointNamesMapToSkeletonBones) {
  const Skeleton& s = full_body().skeleton();
  EXPECT_EQ(bvh_to_bone("upperarm01.L", s), "upperarm01.L");
  EXPECT_EQ(bvh_to_bone("UpArm_L", s), "upperarm01.L");
  EXPECT_EQ(bvh_to_bone("LoLeg_R", s), "lowerleg01.R");
  EXPECT_EQ(bvh_to_bone("Spine3", s), "spine01");
  EXPECT_EQ(bvh_to_bone("Index2_R", s), "finger2-2.R");
  EXPECT_EQ(bvh_to_bone("__Clavicle_L", s), "");
  EXPECT_EQ(bvh_to_bone("Hips", s), "");
  EXPECT_EQ(bvh_to_bone("metatarsal1.L", s), "");  // not in the default skeleton
  // Rest directions agree (the BVH axes are matched: the shipped files are Z-up): on the
  // default skeleton's own motions, the limb bones are within 10 degrees.
  const BvhMotion t = read_bvh(test::asset("tpose.bvh"));
  for (const std::string& line : bvh_mapping_report(s, t)) {
    const std::string bone = line.substr(0, line.find(" ->"));
    const double deg = std::stod(line.substr(line.rfind(": ") + 2));
    for (const char* limb : {"upperarm01", "upperarm02", "lowerarm01", "upperleg02", "lowerleg01",
                             "foot.", "spine05", "spine01", "head"})
      if (bone.rfind(limb, 0) == 0) {
        EXPECT_LT(deg, 10) << line;
      }
  }
}

TEST(Limits, TableIsMirroredAndDerivedLimitsContainIt) {
  const Skeleton& s = full_body().skeleton();
  const JointLimits A = anatomical_limits(s);
  const JointLimits& D = full_body().limits();
  ASSERT_EQ(D.bones.size(), size_t(s.num_bones()));
  for (int b = 0; b < s.num_bones(); ++b) {
    const std::string& n = s.bone(b).name;
    for (size_t k = 0; k < 3; ++k) {
      const AngleRange a = A.bones[size_t(b)].axis[k], d = D.bones[size_t(b)].axis[k];
      EXPECT_LE(d.lo, a.lo);
      EXPECT_GE(d.hi, a.hi);
      EXPECT_GE(d.lo, a.lo - 15 * kDeg - 1e-12) << n;  // capped widening
      EXPECT_LE(d.hi, a.hi + 15 * kDeg + 1e-12) << n;
      EXPECT_TRUE(d.contains(0)) << n;
    }
    if (n.size() > 2 && n.compare(n.size() - 2, 2, ".L") == 0) {
      const int r = s.index(n.substr(0, n.size() - 2) + ".R");
      for (const JointLimits* L : {&A, &D}) {
        const JointLimit& l = L->bones[size_t(b)];
        const JointLimit& m = L->bones[size_t(r)];
        EXPECT_EQ(l.axis[0].lo, m.axis[0].lo) << n;
        EXPECT_EQ(l.axis[0].hi, m.axis[0].hi) << n;
        for (size_t k = 1; k < 3; ++k) {
          EXPECT_EQ(l.axis[k].lo, -m.axis[k].hi) << n;
          EXPECT_EQ(l.axis[k].hi, -m.axis[k].lo) << n;
        }
      }
    }
  }
  // The limbs the sampler needs are free, the face is not.
  for (const char* n : {"upperarm01.L", "lowerarm01.R", "upperleg01.L", "lowerleg01.R", "spine03"})
    EXPECT_FALSE(D.bones[size_t(s.index(n))].fixed()) << n;
  for (const char* n : {"root", "jaw", "eye.L", "tongue01", "toe1-1.L", "pelvis.L"})
    EXPECT_TRUE(D.bones[size_t(s.index(n))].fixed()) << n;
  // Elbow flexion (-x) reaches the anatomical 150 degrees from straight (rest: ~46 flexed).
  EXPECT_LE(D.bones[size_t(s.index("lowerarm01.L"))].axis[0].lo, -100 * kDeg);
}

TEST(Limits, MotionRangesSeeTheWalk) {
  const Skeleton& s = full_body().skeleton();
  const MotionRanges r = motion_ranges(s, {read_bvh(asset("walk1.bvh"))});
  const int hip = s.index("upperleg01.L"), knee = s.index("lowerleg01.L");
  EXPECT_EQ(r.frames[size_t(hip)], 14);
  // Walking: the hip flexes and extends (+x flexion), the knee flexes (-x).
  EXPECT_GT(r.range[size_t(hip)][0].width(), 30 * kDeg);
  EXPECT_LT(r.range[size_t(knee)][0].lo, -40 * kDeg);
  EXPECT_EQ(r.frames[size_t(s.index("toe1-1.L"))], 0);
}

}  // namespace
}  // namespace lcol
