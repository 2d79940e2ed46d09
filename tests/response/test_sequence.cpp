// SequenceMotion (response/sequence.h) on small hand-made frames with known figures: a
// correction that stays put jumps 0, one switching on jumps by its size, uniform motion has
// no acceleration and a jittered answer does; the summary picks the largest jump's frame.
// smooth_corrections on a square sheet and a vertical card that dips through it in one
// frame: the filter's values by hand where every change is free, the colliding frame's own
// correction kept where the filtered one would not separate the two (released around the
// colliding faces, or a share of it), every answer free by the brute-force triangle test,
// and the same answers on one thread and on two.
#include "response/sequence.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>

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

// A unit sheet at z = 0 (vertices 0-3) and a vertical card (vertices 4-7) centred at height h
// over the sheet's middle, half a unit tall: it crosses the sheet for |h| < 0.5.
Faces sheet_and_card_faces() {
  Faces F(4, 3);
  F << 0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7;
  return F;
}
Vertices sheet_and_card(double h) {
  Vertices V(8, 3);
  V << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0,  //
      0.25, 0.5, h - 0.5, 0.75, 0.5, h - 0.5, 0.75, 0.5, h + 0.5, 0.25, 0.5, h + 0.5;
  return V;
}
bool free_by_brute_force(const Vertices& V) {
  return !brute_force_self_collisions(V, sheet_and_card_faces()).colliding();
}

// Frames 0-6: the card at h = 1.5 except frame 3, where it dips to 0.3 through the sheet; the
// answer of frame 3 lifts the card by 0.3 (bottom at 0.1), the others are their inputs.
struct Dip {
  std::vector<Vertices> in, out;
  std::vector<bool> certified = std::vector<bool>(7, true);
  Vertices lift = Vertices::Zero(8, 3);
  Dip() {
    for (int r = 4; r < 8; ++r) lift(r, 2) = 0.3;
    for (int t = 0; t < 7; ++t) {
      in.push_back(sheet_and_card(t == 3 ? 0.3 : 1.5));
      out.push_back(t == 3 ? Vertices(in.back() + lift) : in.back());
    }
  }
};

TEST(SmoothCorrections, FiltersTheCorrectionsWhereTheChangeIsFree) {
  const Dip d;
  const SelfCollisionDetector exact(sheet_and_card_faces(), d.in[0]);
  ASSERT_TRUE(exact.collides(d.in[3]));
  ASSERT_FALSE(exact.collides(d.out[3]));
  SmoothOptions o;
  o.sigma = 1.0, o.passes = 1, o.shares = {1.0}, o.release_rechecks = 0;
  const SmoothedSequence s = smooth_corrections(exact, d.in, d.out, d.certified, o);
  ASSERT_EQ(s.answers.size(), 7u);
  // The window is 3 frames either side, cut at the ends: frame t's weight sum is over
  // max(0, t-3) .. min(6, t+3).
  const auto g = [](int k) { return std::exp(-0.5 * k * k); };
  for (int t = 0; t < 7; ++t) {
    if (t == 3) continue;
    double wsum = 0;
    for (int u = std::max(0, t - 3); u <= std::min(6, t + 3); ++u) wsum += g(u - t);
    const Vertices want = d.in[size_t(t)] + g(t - 3) / wsum * d.lift;
    EXPECT_LT((s.answers[size_t(t)] - want).cwiseAbs().maxCoeff(), 1e-15) << "frame " << t;
    EXPECT_TRUE(s.changed[size_t(t)]);
    EXPECT_EQ(s.exact_checks[size_t(t)], 1);
  }
  // Frame 3's filtered lift (0.3 / 2.5) leaves the card through the sheet: its own correction
  // stays, bit for bit.
  EXPECT_FALSE(s.changed[3]);
  EXPECT_EQ(s.exact_checks[3], 1);
  EXPECT_TRUE((s.answers[3].array() == d.out[3].array()).all());
  EXPECT_EQ(s.frames_changed, 6);
  EXPECT_EQ(s.total_checks, 7);
  for (const Vertices& A : s.answers) EXPECT_TRUE(free_by_brute_force(A));
  // A window wider than the sequence (its half width is cut at the frame count): the plain
  // mean of the 7 corrections.
  o.sigma = 1e300;
  const SmoothedSequence wide = smooth_corrections(exact, d.in, d.out, d.certified, o);
  for (size_t t = 0; t < 7; ++t)
    if (t != 3) {
      EXPECT_LT((wide.answers[t] - (d.in[t] + d.lift / 7)).cwiseAbs().maxCoeff(), 1e-15) << t;
    }
  EXPECT_FALSE(wide.changed[3]);
}

TEST(SmoothCorrections, EveryAnswerStaysFreeAndUncertifiedFramesStayAsTheyWere) {
  Dip d;
  const SelfCollisionDetector exact(sheet_and_card_faces(), d.in[0]);
  // One pass with the default release and shares: frame 3's filtered lift 0.3 / w (w = the
  // window's weight sum, 0.12) leaves the card through the sheet; releasing the colliding
  // faces releases every vertex (nothing of the change kept: 2 checks); half the way there
  // keeps the card's bottom 0.0099 above the sheet (1 check).
  SmoothOptions one;
  one.passes = 1;
  const SmoothedSequence p = smooth_corrections(exact, d.in, d.out, d.certified, one);
  const double w = 1 + 2 * (std::exp(-0.5) + std::exp(-2.0) + std::exp(-4.5));
  EXPECT_EQ(p.exact_checks[3], 3);
  EXPECT_TRUE(p.changed[3]);
  EXPECT_NEAR(p.answers[3](4, 2) - d.in[3](4, 2), 0.3 + 0.5 * (0.3 / w - 0.3), 1e-15);
  // Defaults (sigma 1, 10 passes).
  const SmoothedSequence s = smooth_corrections(exact, d.in, d.out, d.certified);
  for (size_t t = 0; t < 7; ++t) EXPECT_TRUE(free_by_brute_force(s.answers[t])) << "frame " << t;
  // The ease: the lift falls off with the distance from frame 3, symmetrically.
  const auto lift_of = [&](size_t t) { return s.answers[t](4, 2) - d.in[t](4, 2); };
  EXPECT_GT(lift_of(3), lift_of(2));
  EXPECT_GT(lift_of(2), lift_of(1));
  EXPECT_GT(lift_of(1), lift_of(0));
  EXPECT_GT(lift_of(0), 0.0);
  EXPECT_NEAR(lift_of(2), lift_of(4), 1e-15);
  EXPECT_NEAR(lift_of(0), lift_of(6), 1e-15);
  // Frame 3 uncertified (its answer: the colliding input): left unchanged and unchecked;
  // its correction (0) enters its neighbours' averages, which then stay 0.
  d.out[3] = d.in[3];
  d.certified[3] = false;
  const SmoothedSequence u = smooth_corrections(exact, d.in, d.out, d.certified);
  EXPECT_EQ(u.frames_changed, 0);
  EXPECT_EQ(u.total_checks, 0);
  for (size_t t = 0; t < 7; ++t) EXPECT_TRUE((u.answers[t].array() == d.out[t].array()).all());
}

// The release: a second card far from the sheet (vertices 8-11, 3 units away in x) is moved
// sideways by frame 3's answer too. Frame 3's filtered change collides where the first card
// crosses the sheet; released there, the first card and the sheet keep frame 3's own
// correction and the second card takes its filtered one: free, and kept.
TEST(SmoothCorrections, ACollidingChangeIsReleasedWhereItCollides) {
  Faces F(6, 3);
  F << 0, 1, 2, 0, 2, 3, 4, 5, 6, 4, 6, 7, 8, 9, 10, 8, 10, 11;
  const auto scene = [](double h) {
    Vertices V(12, 3);
    V.topRows(8) = sheet_and_card(h);
    V.bottomRows(4) = sheet_and_card(h).middleRows(4, 4);
    V.bottomRows(4).col(0).array() += 3;
    return V;
  };
  std::vector<Vertices> in, out;
  Vertices corr = Vertices::Zero(12, 3);
  for (int r = 4; r < 8; ++r) corr(r, 2) = 0.3;   // the first card lifted clear
  for (int r = 8; r < 12; ++r) corr(r, 1) = 0.6;  // the second moved sideways
  for (int t = 0; t < 7; ++t) {
    in.push_back(scene(t == 3 ? 0.3 : 1.5));
    out.push_back(t == 3 ? Vertices(in.back() + corr) : in.back());
  }
  const SelfCollisionDetector exact(F, in[0]);
  SmoothOptions o;
  o.passes = 1;
  const SmoothedSequence s = smooth_corrections(exact, in, out, std::vector<bool>(7, true), o);
  const double w = 1 + 2 * (std::exp(-0.5) + std::exp(-2.0) + std::exp(-4.5));
  ASSERT_TRUE(s.changed[3]);
  EXPECT_EQ(s.exact_checks[3], 2);  // the full change, then released once
  // The sheet and the first card (the colliding faces' vertices) as frame 3's answer had them.
  EXPECT_TRUE((s.answers[3].topRows(8).array() == out[3].topRows(8).array()).all());
  // The second card, more than 4 rings away (another component): the filtered shift.
  for (int r = 8; r < 12; ++r) EXPECT_NEAR(s.answers[3](r, 1) - in[3](r, 1), 0.6 / w, 1e-15);
  for (const Vertices& A : s.answers) EXPECT_FALSE(brute_force_self_collisions(A, F).colliding());
  // Without the release the half share is the best: the whole change halved.
  o.release_rechecks = 0;
  const SmoothedSequence h = smooth_corrections(exact, in, out, std::vector<bool>(7, true), o);
  EXPECT_EQ(h.exact_checks[3], 2);
  for (int r = 8; r < 12; ++r) EXPECT_NEAR(h.answers[3](r, 1) - in[3](r, 1), 0.6 + 0.5 * (0.6 / w - 0.6), 1e-15);
}

// Frames far from any correction get only the Gaussian's tails: below min_change (of the
// first input's bounding-box diagonal) they are not made, so those frames stay as given.
TEST(SmoothCorrections, FramesFarFromAnyCorrectionStayAsGiven) {
  std::vector<Vertices> in, out;
  Vertices lift = Vertices::Zero(8, 3);
  for (int r = 4; r < 8; ++r) lift(r, 2) = 0.3;
  for (int t = 0; t < 41; ++t) {
    in.push_back(sheet_and_card(t == 20 ? 0.3 : 1.5));
    out.push_back(t == 20 ? Vertices(in.back() + lift) : in.back());
  }
  const SelfCollisionDetector exact(sheet_and_card_faces(), in[0]);
  const std::vector<bool> ok(41, true);
  const SmoothedSequence s = smooth_corrections(exact, in, out, ok);  // 10 passes, min_change 1e-6
  const double tiny = 1e-6 * std::sqrt(1.0 + 1.0 + 4.0);             // the diagonal: 1 x 1 x 2
  // The frames changed are one block around the dip (the tails fade with the distance); each
  // moved by more than the threshold; the frames outside it were not even checked.
  int unchanged = 0, first = -1, last = -1;
  for (int t = 0; t < 41; ++t) {
    if (s.changed[size_t(t)]) {
      if (first < 0) first = t;
      last = t;
      EXPECT_GT((s.answers[size_t(t)] - out[size_t(t)]).rowwise().norm().maxCoeff(), tiny) << t;
    } else {
      ++unchanged;
    }
  }
  ASSERT_GE(first, 0);
  EXPECT_EQ(last - first + 1, 41 - unchanged);  // no gap in the block
  EXPECT_LT(first, 20);
  EXPECT_GT(last, 20);
  for (int t = 0; t < 41; ++t) {
    if (t < first || t > last) {
      EXPECT_EQ(s.exact_checks[size_t(t)], 0) << t;
    }
  }
  EXPECT_FALSE(s.changed[0]);
  EXPECT_FALSE(s.changed[40]);
  EXPECT_EQ(s.exact_checks[0], 0);
  EXPECT_TRUE(s.changed[19] && s.changed[21]);
  EXPECT_GE(unchanged, 10);
  // min_change 0: the tails reach the ends too (10 passes of 3 frames each way) and are
  // checked there, though what they add may round away.
  SmoothOptions all;
  all.min_change = 0;
  const SmoothedSequence a = smooth_corrections(exact, in, out, ok, all);
  EXPECT_GT(a.exact_checks[0], 0);
  EXPECT_GT(a.exact_checks[40], 0);
  EXPECT_GT(a.total_checks, s.total_checks);
  EXPECT_LT((a.answers[0] - out[0]).cwiseAbs().maxCoeff(), 10 * tiny);
}

TEST(SmoothCorrections, OneThreadAndTwoGiveTheSameAnswers) {
  Dip d;
  // Two dips, so that the windows overlap and later passes see changed neighbours.
  d.in.push_back(sheet_and_card(0.2));
  d.out.push_back(d.in.back() + d.lift + d.lift);
  d.certified.push_back(true);
  const SelfCollisionDetector exact(sheet_and_card_faces(), d.in[0]);
  SmoothOptions o;
  o.passes = 4;
  SmoothedSequence one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = smooth_corrections(exact, d.in, d.out, d.certified, o);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = smooth_corrections(exact, d.in, d.out, d.certified, o);
  }
  ASSERT_EQ(one.answers.size(), 8u);
  for (size_t t = 0; t < 8; ++t) {
    EXPECT_TRUE((one.answers[t].array() == two.answers[t].array()).all()) << "frame " << t;
    EXPECT_TRUE(free_by_brute_force(one.answers[t]));
  }
  EXPECT_EQ(one.exact_checks, two.exact_checks);
}

TEST(SmoothCorrections, BadArgumentsAreRefused) {
  const Dip d;
  const SelfCollisionDetector exact(sheet_and_card_faces(), d.in[0]);
  std::vector<bool> six(6, true);
  EXPECT_THROW(smooth_corrections(exact, d.in, d.out, six), InvalidArgument);
  for (double sigma : {0.0, -1.0, std::nan("")}) {
    SmoothOptions o;
    o.sigma = sigma;
    EXPECT_THROW(smooth_corrections(exact, d.in, d.out, d.certified, o), InvalidArgument);
  }
  SmoothOptions o;
  o.passes = 0;
  EXPECT_THROW(smooth_corrections(exact, d.in, d.out, d.certified, o), InvalidArgument);
  o = {};
  o.min_change = -1;
  EXPECT_THROW(smooth_corrections(exact, d.in, d.out, d.certified, o), InvalidArgument);
  o = {};
  o.release_rechecks = -1;
  EXPECT_THROW(smooth_corrections(exact, d.in, d.out, d.certified, o), InvalidArgument);
  o = {};
  o.shares = {1.0, 0.0};
  EXPECT_THROW(smooth_corrections(exact, d.in, d.out, d.certified, o), InvalidArgument);
  o.shares = {};
  EXPECT_THROW(smooth_corrections(exact, d.in, d.out, d.certified, o), InvalidArgument);
  std::vector<Vertices> small = d.out;
  small[5] = Vertices::Zero(4, 3);
  EXPECT_THROW(smooth_corrections(exact, d.in, small, d.certified), InvalidArgument);
  // No frames: nothing to do.
  EXPECT_TRUE(smooth_corrections(exact, {}, {}, {}).answers.empty());
}

}  // namespace
