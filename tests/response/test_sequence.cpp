// SequenceMotion (response/sequence.h) on small hand-made frames with known figures: a
// correction that stays put jumps 0, one switching on jumps by its size, uniform motion has
// no acceleration and a jittered answer does; the summary picks the largest jump's frame.
#include "response/sequence.h"

#include <gtest/gtest.h>

#include "mesh/errors.h"

namespace {

using namespace lcol;

Vertices square(double x) {
  Vertices V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  V.col(0).array() += x;
  return V;
}

TEST(SequenceMotion, KnownJumpsAndAccelerations) {
  SequenceMotion m;
  EXPECT_EQ(m.summary().jump_max_frame, -1);
  Vertices lift = Vertices::Zero(4, 3);
  lift.col(2).setConstant(0.5);  // a correction of 0.5 at every vertex
  Vertices half = Vertices::Zero(4, 3);
  half(0, 2) = 2.0;  // 2 at one vertex of four: mean 0.5
  // Frames: the body moves 0.1 per frame in x (no acceleration of its own).
  m.add(square(0.0), square(0.0));                // 0: untouched
  m.add(square(0.1), square(0.1) + lift);         // 1: the correction switches on: jump 0.5
  m.add(square(0.2), square(0.2) + lift);         // 2: it stays: jump 0
  m.add(square(0.3), square(0.3) + lift + half);  // 3: one vertex more: jump 0.5
  m.add(square(0.4), square(0.4));                // 4: off again: |lift + half| per vertex
  ASSERT_EQ(m.frames(), 5);
  ASSERT_EQ(m.jumps().size(), 4u);
  ASSERT_EQ(m.corrections().size(), 5u);
  EXPECT_EQ(m.corrections()[0], 0.0);
  EXPECT_NEAR(m.corrections()[1], 0.5, 1e-15);
  EXPECT_NEAR(m.corrections()[3], 1.0, 1e-15);  // three vertices 0.5, one 2.5
  EXPECT_NEAR(m.corrections()[4], 0.0, 1e-15);
  EXPECT_NEAR(m.jumps()[0], 0.5, 1e-15);
  EXPECT_NEAR(m.jumps()[1], 0.0, 1e-15);
  EXPECT_NEAR(m.jumps()[2], 0.5, 1e-15);
  EXPECT_NEAR(m.jumps()[3], (3 * 0.5 + 2.5) / 4, 1e-15);  // three vertices 0.5, one 2.5
  // The inputs move uniformly: second differences 0 (to rounding).
  ASSERT_EQ(m.acceleration_in().size(), 3u);
  for (double a : m.acceleration_in()) EXPECT_NEAR(a, 0.0, 1e-15);
  // The answers' second differences are the corrections': C2 - 2 C1 + C0 etc.
  EXPECT_NEAR(m.acceleration_out()[0], 0.5, 1e-15);               // lift - 2 lift + 0 = -lift
  EXPECT_NEAR(m.acceleration_out()[1], 0.5, 1e-15);               // half: mean 0.5
  EXPECT_NEAR(m.acceleration_out()[2], (4.5 + 3 * 0.5) / 4, 1e-15);  // 0 - 2 (lift + half) + lift
  const SequenceMotion::Summary s = m.summary();
  EXPECT_EQ(s.frames, 5);
  EXPECT_EQ(s.jump_max_frame, 4);
  EXPECT_NEAR(s.jump_max, 1.0, 1e-15);
  EXPECT_NEAR(s.jump_mean, (0.5 + 0 + 0.5 + 1.0) / 4, 1e-15);
  EXPECT_NEAR(s.jump_median, 0.5, 1e-15);
  EXPECT_NEAR(s.acceleration_in, 0.0, 1e-15);
  EXPECT_NEAR(s.acceleration_out, (0.5 + 0.5 + 1.5) / 3, 1e-15);
}

TEST(SequenceMotion, FramesOfAnotherSizeAreRefused) {
  SequenceMotion m;
  EXPECT_THROW(m.add(square(0), Vertices::Zero(3, 3)), InvalidArgument);
  m.add(square(0), square(0));
  EXPECT_THROW(m.add(Vertices::Zero(5, 3), Vertices::Zero(5, 3)), InvalidArgument);
  EXPECT_EQ(m.frames(), 1);
}

}  // namespace
