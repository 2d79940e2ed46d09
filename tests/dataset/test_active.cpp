// Labelling arbitrary codes, files of such codes, and active learning (issue 7) on a tiny
// pinched-tube pose space trained in memory: label_codes equals augment, the budget is spent
// exactly, the chosen codes lie nearer the boundary than the candidates, runs are
// deterministic and resume to the same result, and the command works through the CLI.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "../common/cli.h"
#include "../common/temp_dir.h"
#include "../common/tube_model.h"
#include "collision/clearance.h"
#include "collision/contacts.h"
#include "data/active.h"
#include "data/samples.h"
#include "mesh/output_lock.h"
#include "mesh/errors.h"
#include "mesh/io.h"
#include "nn/detector.h"
#include "nn/pose_space.h"

using namespace lcol;
namespace fs = std::filesystem;

namespace {

std::string temp(const std::string& name) { return test::fresh_temp_dir("active_" + name); }

std::string bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// The pinched tube of test_samples.cpp: box samples both collide and do not.
const std::string& model_dir() {
  static const std::string dir = [] {
    const PoseSpace space = test::tube_model().space;
    const std::string d = temp("model");
    space.save(d);
    return d;
  }();
  return dir;
}

const PoseSpace& space() {
  static const PoseSpace s = PoseSpace::load(model_dir());
  return s;
}

void expect_same_data(const LabelledSamples& a, const LabelledSamples& b) {
  EXPECT_EQ(a.zall, b.zall);
  EXPECT_EQ(a.domain_energy, b.domain_energy);
  EXPECT_EQ(a.energy, b.energy);
  EXPECT_EQ(a.pairs, b.pairs);
  EXPECT_EQ(a.colliding, b.colliding);
}

ActiveOptions small_active() {
  ActiveOptions o;
  o.budget = 160;
  o.rounds = 2;
  o.initial = 80;
  o.seed = 3;
  o.candidates = 600;
  o.block = 16;
  o.threads = 1;
  o.det.cse_hidden = {32, 16};
  o.det.cp_hidden = {16};
  o.det.classifier_hidden = {8};
  o.det.epochs = 30;
  o.det.batch = 16;
  o.det.lr = 1e-2;
  o.det.variant = DetectorVariant::Entropy;  // the tube's energies are tiny: classify only
  o.round_epochs = 15;
  return o;
}

struct Stop {};

// A uniform test set (DIR/test.h5) with a seed the run never uses; returns its path.
std::string uniform_test_set(const std::string& dir, std::int64_t samples, std::uint64_t seed) {
  AugmentOptions a;
  a.samples = samples;
  a.seed = seed;
  a.threads = 1;
  augment_samples(model_dir(), dir + "/test.h5", a);
  return dir + "/test.h5";
}

}  // namespace

TEST(LabelCodes, AgreesWithAugmentAndIgnoresOrderAndThreads) {
  const std::string dir = temp("label");
  AugmentOptions a;
  a.samples = 40;
  a.seed = 9;
  a.block = 16;
  a.threads = 2;
  augment_samples(model_dir(), dir + "/aug.h5", a);
  const LabelledSamples ref = read_samples(dir + "/aug.h5");
  const MatrixXfR Z = space().box().sample(9, 0, 40);
  expect_same_data(label_codes(space(), Z, 1), ref);
  // Reversed order, two threads: row for row the same labels.
  const MatrixXfR R = Z.colwise().reverse();
  const LabelledSamples rev = label_codes(space(), R, 2);
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(rev.energy[39 - i], ref.energy[i]);
    EXPECT_EQ(rev.pairs[39 - i], ref.pairs[i]);
    EXPECT_EQ(rev.colliding[39 - i], ref.colliding[i]);
    EXPECT_EQ(rev.domain_energy.row(39 - i), ref.domain_energy.row(i));
  }
  EXPECT_GT(ref.colliding.cast<int>().sum(), 0);
  EXPECT_LT(ref.colliding.cast<int>().sum(), 40);
  EXPECT_THROW(label_codes(space(), MatrixXfR::Zero(2, space().latent_dim() + 1)), InvalidArgument);
}

TEST(CodesFile, ReadTrainedDecodedLikeAugmentsButNeverMergedOrResumed) {
  const std::string dir = temp("codes");
  const MatrixXfR Z = space().box().sample(77, 5, 12);
  const LabelledSamples s = label_codes(space(), Z, 1);
  write_codes_file(dir + "/c.h5", model_fingerprint(model_dir()), space(), s, 77);
  expect_same_data(read_samples(dir + "/c.h5"), s);
  const SamplesInfo in = read_samples_info(dir + "/c.h5");
  EXPECT_EQ(in.source, "codes");
  EXPECT_EQ(in.seed, 77u);
  EXPECT_EQ(in.rows, 12);
  EXPECT_EQ(in.model_fingerprint, model_fingerprint(model_dir()));
  // Augment's files keep no source attribute (read as uniform).
  AugmentOptions a;
  a.samples = 8;
  a.seed = 1;
  a.threads = 1;
  augment_samples(model_dir(), dir + "/u.h5", a);
  EXPECT_EQ(read_samples_info(dir + "/u.h5").source, "uniform");
  // decode reads it; merge and augment refuse it.
  decode_samples(model_dir(), dir + "/c.h5", 3, 5, dir + "/dec");
  EXPECT_TRUE(fs::exists(dir + "/dec/4.obj"));
  EXPECT_THROW(merge_samples({dir + "/c.h5"}, dir + "/m.h5"), InvalidArgument);
  a.samples = 12;
  a.seed = 77;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/c.h5", a), InvalidArgument);
  EXPECT_THROW(write_codes_rows(dir + "/u.h5", 0, s), InvalidArgument);
  // A partly filled file reads as its done prefix; rewriting from a row clears the rows after.
  create_codes_file(dir + "/p.h5", model_dir(), space(), 10, 1);
  EXPECT_EQ(read_samples(dir + "/p.h5").size(), 0);
  LabelledSamples four;
  four.zall = s.zall.topRows(4);
  four.domain_energy = s.domain_energy.topRows(4);
  four.energy = s.energy.head(4);
  four.pairs = s.pairs.head(4);
  four.colliding = s.colliding.head(4);
  write_codes_rows(dir + "/p.h5", 0, four);
  EXPECT_EQ(read_samples(dir + "/p.h5").size(), 4);
  LabelledSamples one;
  one.zall = s.zall.bottomRows(1);
  one.domain_energy = s.domain_energy.bottomRows(1);
  one.energy = s.energy.tail(1);
  one.pairs = s.pairs.tail(1);
  one.colliding = s.colliding.tail(1);
  write_codes_rows(dir + "/p.h5", 2, one);
  const LabelledSamples p = read_samples(dir + "/p.h5");
  ASSERT_EQ(p.size(), 3);
  EXPECT_EQ(p.zall.row(2), s.zall.row(11));
  EXPECT_THROW(write_codes_rows(dir + "/p.h5", 8, four), InvalidArgument);
}

TEST(Active, ScheduleSpendsTheBudgetExactly) {
  EXPECT_EQ(active_schedule(100, 3, 10), (std::vector<std::int64_t>{10, 30, 30, 30}));
  EXPECT_EQ(active_schedule(101, 3, 0), (std::vector<std::int64_t>{25, 26, 25, 25}));
  EXPECT_EQ(active_schedule(7, 0, 0), (std::vector<std::int64_t>{7}));
  EXPECT_THROW(active_schedule(10, 2, 11), InvalidArgument);
  EXPECT_THROW(active_schedule(0, 2, 0), InvalidArgument);
  // Every round must get labels (a round of none crashed on its zero candidates).
  EXPECT_THROW(active_schedule(100, 1, 100), InvalidArgument);
  EXPECT_THROW(active_schedule(100, 2, 99), InvalidArgument);
  EXPECT_EQ(active_schedule(100, 2, 98), (std::vector<std::int64_t>{98, 1, 1}));
}

TEST(Active, BudgetBoundaryDeterminismAndResume) {
  const std::string dir = temp("run");
  ActiveOptions o = small_active();
  o.test_data = uniform_test_set(dir, 400, 1234);
  std::atomic<long> labels{0};
  o.on_label = [&] { ++labels; };
  const ActiveSummary s = active_learning(model_dir(), dir + "/a/det.pt", o);
  EXPECT_TRUE(s.complete);
  EXPECT_EQ(s.labels_used, 160);
  EXPECT_EQ(labels.load(), 160);  // every label computed once, none more
  ASSERT_EQ(s.rounds.size(), 3u);
  const LabelledSamples lab = read_samples(dir + "/a/det.pt.samples.h5");
  EXPECT_EQ(lab.size(), 160);
  EXPECT_EQ(read_samples_info(dir + "/a/det.pt.samples.h5").first_missing, -1);
  // Round 0 is augment's uniform set of the same seed.
  EXPECT_EQ(lab.zall.topRows(80), space().box().sample(3, 0, 80));
  // The labels in the file are exact.
  expect_same_data(label_codes(space(), lab.zall, 1), lab);
  std::int64_t sum = 0;
  for (const ActiveRound& r : s.rounds) {
    sum += r.labels;
    EXPECT_EQ(r.labels_used, sum);
    EXPECT_TRUE(r.tested);
    EXPECT_EQ(r.test.samples, 400);
    std::printf("round %d: %lld labels, chosen |p-0.5| %.3f, candidates %.3f, previous right %.2f, "
                "colliding %.2f, test classify %.3f (fn %.3f), %.2f s\n",
                r.round, (long long)r.labels, r.chosen_uncertainty, r.candidate_uncertainty,
                r.chosen_accuracy, r.colliding_share, r.test.classify, r.test.fn_rate, r.seconds);
    if (r.round > 0) {
      EXPECT_EQ(r.candidates, 600);
      EXPECT_LT(r.chosen_uncertainty, r.candidate_uncertainty);
    }
  }
  EXPECT_EQ(sum, 160);
  EXPECT_TRUE(fs::exists(dir + "/a/det.pt"));
  EXPECT_TRUE(fs::exists(dir + "/a/det.pt.round2.pt"));
  EXPECT_FALSE(fs::exists(dir + "/a/det.pt.round1.pt"));
  EXPECT_FALSE(fs::exists(dir + "/a/det.pt.checkpoint"));
  const CollisionDetectorNet net = CollisionDetectorNet::load(dir + "/a/det.pt");
  EXPECT_EQ(net.trained_samples(), 160);
  // Uniform sampling at the same budget (the same detector options, no rounds), for the log.
  {
    const LabelledSamples uni = label_codes(space(), space().box().sample(3, 0, 160), 1);
    const CollisionDetectorNet u = CollisionDetectorNet::train(uni, 3, o.det);
    const DetectorEvaluation eu = evaluate(u, read_samples(dir + "/test.h5"));
    std::printf("uniform, 160 labels: test classify %.3f (fn %.3f); active: %.3f (fn %.3f)\n", eu.classify,
                eu.fn_rate, s.rounds.back().test.classify, s.rounds.back().test.fn_rate);
  }
  // Rerunning a finished run does nothing.
  labels = 0;
  const ActiveSummary again = active_learning(model_dir(), dir + "/a/det.pt", o);
  EXPECT_EQ(again.rounds_run, 0);
  EXPECT_EQ(labels.load(), 0);
  EXPECT_EQ(again.rounds.size(), 3u);
  EXPECT_DOUBLE_EQ(again.rounds.back().test.classify, s.rounds.back().test.classify);
  // A kill after the state recorded the last round but before the latest detector was
  // written: the rerun writes it from the round's file, byte for byte.
  {
    auto bytes = [](const std::string& f) {
      std::ifstream in(f, std::ios::binary);
      return std::string(std::istreambuf_iterator<char>(in), {});
    };
    const std::string before = bytes(dir + "/a/det.pt");
    fs::remove(dir + "/a/det.pt");
    active_learning(model_dir(), dir + "/a/det.pt", o);
    EXPECT_EQ(bytes(dir + "/a/det.pt"), before);
  }
  // The deferral share is recorded per round and read back from the state file.
  for (size_t k = 0; k < s.rounds.size(); ++k) {
    EXPECT_GE(s.rounds[k].test.defer_share, 0.0);
    EXPECT_LE(s.rounds[k].test.defer_share, 1.0);
    EXPECT_DOUBLE_EQ(again.rounds[k].test.defer_share, s.rounds[k].test.defer_share);
  }
  EXPECT_DOUBLE_EQ(again.rounds.back().test.defer_share,
                   evaluate(net, read_samples(dir + "/test.h5")).defer_share);
  // Other arguments are refused.
  ActiveOptions other = o;
  other.budget = 80;
  EXPECT_THROW(active_learning(model_dir(), dir + "/a/det.pt", other), InvalidArgument);

  // Interrupted twice: while labelling round 1 (after two committed blocks), then while
  // training round 2 (from its checkpoint); resumed, the same labels and the same detector.
  ActiveOptions cut = o;
  long n = 0;
  cut.on_label = [&] {
    if (++n == 80 + 36) throw Stop{};
  };
  EXPECT_THROW(active_learning(model_dir(), dir + "/b/det.pt", cut), Stop);
  EXPECT_EQ(read_samples_info(dir + "/b/det.pt.samples.h5").done, 80 + 32);
  cut.on_label = {};
  int epochs_seen = 0;
  cut.on_epoch = [&](const DetectorProgress&) {
    if (++epochs_seen == 17) throw Stop{};  // round 1 (15 epochs) done, round 2 in its 2nd
  };
  EXPECT_THROW(active_learning(model_dir(), dir + "/b/det.pt", cut), Stop);
  long relabelled = 0;
  ActiveOptions resume = o;
  resume.on_label = [&] { ++relabelled; };
  const ActiveSummary r = active_learning(model_dir(), dir + "/b/det.pt", resume);
  EXPECT_TRUE(r.complete);
  EXPECT_EQ(r.labels_used, 160);
  EXPECT_EQ(r.rounds[1].reused, 32);
  expect_same_data(read_samples(dir + "/b/det.pt.samples.h5"), lab);
  const CollisionDetectorNet rnet = CollisionDetectorNet::load(dir + "/b/det.pt");
  EXPECT_EQ(rnet.predict(lab.zall).probability, net.predict(lab.zall).probability);
  EXPECT_DOUBLE_EQ(r.rounds.back().test.classify, s.rounds.back().test.classify);
  EXPECT_EQ(bytes(dir + "/b/det.pt.samples.h5"), bytes(dir + "/a/det.pt.samples.h5"));
}

// A calibration set: uniform codes of their own seed, labelled exactly, counted in the
// budget, never trained on; each round's band is the one evaluate chooses on them, and the
// test set's defer_applied is that band applied (checked against apply_deferral_band). An
// interruption while labelling it resumes to the same files; the state reads back.
TEST(Active, CalibrationSetIsHeldOutAndItsBandIsAppliedToTheTestSet) {
  const std::string dir = temp("calibration");
  ActiveOptions o = small_active();
  o.budget = 200;
  o.calibration = 40;
  o.test_data = uniform_test_set(dir, 300, 4321);
  const LabelledSamples test = read_samples(o.test_data);
  std::atomic<long> labels{0};
  o.on_label = [&] { ++labels; };
  const ActiveSummary s = active_learning(model_dir(), dir + "/a/det.pt", o);
  EXPECT_TRUE(s.complete);
  EXPECT_EQ(s.labels_used, 200);
  EXPECT_EQ(labels.load(), 200);
  EXPECT_EQ(s.calibration, dir + "/a/det.pt.calibration.h5");
  ASSERT_EQ(s.rounds.size(), 3u);
  EXPECT_EQ(s.rounds[0].labels, 80);  // the initial set as without calibration
  EXPECT_EQ(s.rounds[0].labels_used, 40 + 80);
  EXPECT_EQ(s.rounds[1].labels + s.rounds[2].labels, 80);
  // Training labels: the rounds' only; the detector never saw the calibration codes.
  const LabelledSamples lab = read_samples(dir + "/a/det.pt.samples.h5");
  EXPECT_EQ(lab.size(), 160);
  EXPECT_EQ(lab.zall.topRows(80), space().box().sample(3, 0, 80));
  const CollisionDetectorNet net = CollisionDetectorNet::load(dir + "/a/det.pt");
  EXPECT_EQ(net.trained_samples(), 160);
  // The calibration file: the box's codes of calibration_seed, exactly labelled.
  EXPECT_NE(calibration_seed(3), 3u);
  const LabelledSamples cal = read_samples(s.calibration);
  ASSERT_EQ(cal.size(), 40);
  EXPECT_EQ(cal.zall, space().box().sample(calibration_seed(3), 0, 40));
  expect_same_data(label_codes(space(), cal.zall, 1), cal);
  EXPECT_NE(cal.zall.row(0), lab.zall.row(0));
  // The last round's band: chosen on the calibration set, applied to the test set.
  const ActiveRound& last = s.rounds.back();
  ASSERT_TRUE(last.calibrated);
  const DetectorEvaluation ec = evaluate(net, cal);
  EXPECT_EQ(last.calibration.samples, 40);
  EXPECT_DOUBLE_EQ(last.calibration.defer_lo, ec.defer_lo);
  EXPECT_DOUBLE_EQ(last.calibration.defer_hi, ec.defer_hi);
  EXPECT_DOUBLE_EQ(last.calibration.defer_share, ec.defer_share);
  ASSERT_TRUE(last.tested && last.test.defer_applied);
  const DeferralOutcome applied =
      apply_deferral_band(net.probabilities(test.zall), test.colliding, ec.defer_lo, ec.defer_hi);
  EXPECT_EQ(last.test.defer_applied->deferred, applied.deferred);
  EXPECT_EQ(last.test.defer_applied->fp, applied.fp);
  EXPECT_EQ(last.test.defer_applied->fn, applied.fn);
  EXPECT_DOUBLE_EQ(last.test.defer_applied->classify, applied.classify);
  std::printf("calibration band [%g, %g): %.1f%% of the calibration set, %.1f%% of the test set "
              "deferred, test classify %.3f -> %.3f\n",
              ec.defer_lo, ec.defer_hi, 100 * ec.defer_share, 100 * applied.share, last.test.classify,
              applied.classify);
  // The state reads back (infinite band ends included).
  const ActiveSummary again = active_learning(model_dir(), dir + "/a/det.pt", o);
  EXPECT_EQ(again.rounds_run, 0);
  for (size_t k = 0; k < s.rounds.size(); ++k) {
    ASSERT_TRUE(again.rounds[k].calibrated);
    EXPECT_DOUBLE_EQ(again.rounds[k].calibration.defer_lo, s.rounds[k].calibration.defer_lo);
    EXPECT_DOUBLE_EQ(again.rounds[k].calibration.defer_hi, s.rounds[k].calibration.defer_hi);
    ASSERT_TRUE(again.rounds[k].test.defer_applied);
    EXPECT_EQ(again.rounds[k].test.defer_applied->deferred, s.rounds[k].test.defer_applied->deferred);
  }
  // Another calibration size is another run; sizes outside [0, budget) are refused.
  ActiveOptions other = o;
  other.calibration = 20;
  EXPECT_THROW(active_learning(model_dir(), dir + "/a/det.pt", other), InvalidArgument);
  other.calibration = 200;
  EXPECT_THROW(active_learning(model_dir(), dir + "/c/det.pt", other), InvalidArgument);
  other.calibration = -1;
  EXPECT_THROW(active_learning(model_dir(), dir + "/c/det.pt", other), InvalidArgument);
  // Interrupted while labelling the calibration set (after two committed blocks of 16):
  // resumed, the same files and detector.
  ActiveOptions cut = o;
  long n = 0;
  cut.on_label = [&] {
    if (++n == 36) throw Stop{};
  };
  EXPECT_THROW(active_learning(model_dir(), dir + "/b/det.pt", cut), Stop);
  EXPECT_EQ(read_samples_info(dir + "/b/det.pt.calibration.h5").done, 32);
  EXPECT_FALSE(fs::exists(dir + "/b/det.pt.active.json"));
  ActiveOptions resume = o;
  resume.on_label = {};
  const ActiveSummary r = active_learning(model_dir(), dir + "/b/det.pt", resume);
  EXPECT_EQ(r.labels_used, 200);
  EXPECT_EQ(bytes(dir + "/b/det.pt.calibration.h5"), bytes(dir + "/a/det.pt.calibration.h5"));
  EXPECT_EQ(bytes(dir + "/b/det.pt.samples.h5"), bytes(dir + "/a/det.pt.samples.h5"));
  EXPECT_EQ(CollisionDetectorNet::load(dir + "/b/det.pt").probabilities(test.zall), net.probabilities(test.zall));
}

TEST(Active, EnsembleAndBoundaryStrategiesSpendTheBudget) {
  const std::string dir = temp("strategies");
  for (const char* strategy : {"ensemble", "boundary"}) {
    ActiveOptions o = small_active();
    o.budget = 120;
    o.rounds = 1;
    o.strategy = strategy;
    o.ensemble = 2;
    o.uniform_share = 0.25;
    const std::string out = dir + "/" + strategy + ".pt";
    const ActiveSummary s = active_learning(model_dir(), out, o);
    EXPECT_EQ(s.labels_used, 120) << strategy;
    ASSERT_EQ(s.rounds.size(), 2u);
    EXPECT_EQ(s.rounds[1].labels, 40);
    EXPECT_LT(s.rounds[1].chosen_uncertainty, s.rounds[1].candidate_uncertainty) << strategy;
    EXPECT_EQ(read_samples(out + ".samples.h5").size(), 120);
    std::printf("%s: chosen |p-0.5| %.3f vs candidates %.3f\n", strategy, s.rounds[1].chosen_uncertainty,
                s.rounds[1].candidate_uncertainty);
  }
  ActiveOptions bad = small_active();
  bad.strategy = "random";
  EXPECT_THROW(active_learning(model_dir(), dir + "/x.pt", bad), InvalidArgument);
  bad = small_active();
  bad.candidates = 10;  // fewer than a round's labels
  EXPECT_THROW(active_learning(model_dir(), dir + "/x.pt", bad), InvalidArgument);
}

// With the clearance head every label of the run carries the clearance label_codes gives
// (default clearance options), the detector has the head, and a start set without
// clearances is refused.
TEST(Active, ClearanceHeadLabelsEveryRow) {
  const std::string dir = temp("clearance");
  ActiveOptions o = small_active();
  o.budget = 80;
  o.rounds = 0;  // the initial set is the whole budget (a round of no labels is refused)
  o.det.w_clear = 1;
  const std::string out = dir + "/c.pt";
  const ActiveSummary sum = active_learning(model_dir(), out, o);
  EXPECT_EQ(sum.labels_used, 80);
  const LabelledSamples s = read_samples(out + ".samples.h5");
  ASSERT_EQ(s.size(), 80);
  ASSERT_EQ(s.clearance.size(), 80);
  const PoseSpace space = PoseSpace::load(model_dir());
  const ClearanceOptions def;
  EXPECT_EQ(label_codes(space, s.zall, 1, {}, ExtraLabels{def.points, def.exclusion}).clearance, s.clearance);
  EXPECT_EQ(read_samples_info(out + ".samples.h5").clearance_points, def.points);
  EXPECT_TRUE(CollisionDetectorNet::load(out).has_clearance_head());
  // A start set from augment without --clearance cannot feed the head.
  AugmentOptions a;
  a.samples = 30;
  a.seed = 3;
  a.threads = 1;
  augment_samples(model_dir(), dir + "/start.h5", a);
  ActiveOptions bad = o;
  bad.start_data = dir + "/start.h5";
  bad.initial = 0;  // the start set's size
  try {
    active_learning(model_dir(), dir + "/d.pt", bad);
    ADD_FAILURE() << "a start set without clearances was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("no clearance"), std::string::npos) << e.what();
  }
  // ... one with it can.
  a.clearance_points = def.points;
  a.clearance_exclusion = def.exclusion;
  augment_samples(model_dir(), dir + "/startc.h5", a);
  ActiveOptions good = o;
  good.start_data = dir + "/startc.h5";
  good.initial = 0;
  good.rounds = 1;  // the 30 start labels, then one round of 50
  EXPECT_EQ(active_learning(model_dir(), dir + "/e.pt", good).labels_used, 80);
  EXPECT_EQ(read_samples(dir + "/e.pt.samples.h5").clearance.head(30), read_samples(dir + "/startc.h5").clearance);
}

// With the contact head every label of the run (calibration included) carries the contact
// types label_codes gives with --contact-regions R, the state records R, and a start set
// without contact types, or with another R, is refused.
TEST(Active, ContactHeadLabelsEveryRow) {
  const std::string dir = temp("contacts");
  ActiveOptions o = small_active();
  o.budget = 80;
  o.rounds = 1;
  o.initial = 0;  // 32 and 32 after the calibration set
  o.calibration = 16;
  o.det.w_contact = 1;
  o.contact_regions = 4;
  const std::string out = dir + "/c.pt";
  const ActiveSummary sum = active_learning(model_dir(), out, o);
  EXPECT_EQ(sum.labels_used, 80);
  const PoseSpace& sp = space();
  for (const std::string& f : {out + ".samples.h5", out + ".calibration.h5"}) {
    const LabelledSamples s = read_samples(f);
    ASSERT_EQ(s.size(), f == out + ".samples.h5" ? 64 : 16) << f;
    EXPECT_EQ(s.contact_regions, 4) << f;
    EXPECT_EQ(read_samples_info(f).contact_regions, 4) << f;
    EXPECT_EQ(label_codes(sp, s.zall, 1, {}, ExtraLabels{0, 0.12, 4}).contacts, s.contacts) << f;
    EXPECT_EQ(s.clearance.size(), 0) << f;
  }
  // Resuming with another R is a run with other arguments.
  ActiveOptions other = o;
  other.contact_regions = 5;
  EXPECT_THROW(active_learning(model_dir(), out, other), InvalidArgument);
  other.contact_regions = 0;
  EXPECT_THROW(active_learning(model_dir(), dir + "/z.pt", other), InvalidArgument);
  // A start set from augment without --contacts, or with another R, cannot feed the head.
  AugmentOptions a;
  a.samples = 30;
  a.seed = 3;
  a.threads = 1;
  augment_samples(model_dir(), dir + "/start.h5", a);
  a.contact_regions = 3;
  augment_samples(model_dir(), dir + "/start3.h5", a);
  for (const char* f : {"/start.h5", "/start3.h5"}) {
    ActiveOptions bad = o;
    bad.calibration = 0;
    bad.start_data = dir + f;
    bad.initial = 0;  // the start set's size
    try {
      active_learning(model_dir(), dir + "/d.pt", bad);
      ADD_FAILURE() << f << " was accepted";
    } catch (const InvalidArgument& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(std::string(f) == "/start.h5" ? "no contact types" : "3 contact regions"),
                std::string::npos) << what;
      EXPECT_NE(what.find("--contact-regions 4"), std::string::npos) << what;
    }
  }
  EXPECT_FALSE(fs::exists(dir + "/d.pt.samples.h5"));
  // ... one with the run's R can; its rows are copied with their contact types.
  a.contact_regions = 4;
  augment_samples(model_dir(), dir + "/start4.h5", a);
  ActiveOptions good = o;
  good.calibration = 0;
  good.start_data = dir + "/start4.h5";
  good.initial = 0;
  EXPECT_EQ(active_learning(model_dir(), dir + "/e.pt", good).labels_used, 80);
  EXPECT_EQ(read_samples(dir + "/e.pt.samples.h5").contacts.topRows(30), read_samples(dir + "/start4.h5").contacts);
}

// Pretraining round 0's trunk on unlabelled codes: no exact label more than the budget, another
// detector than without it, the same one again (determinism), and a resume with other
// pretraining settings is a run with other arguments.
TEST(Active, PretrainingRoundZeroSpendsNoLabels) {
  const std::string dir = temp("pretrain");
  ActiveOptions o = small_active();
  o.budget = 60;
  o.rounds = 1;
  o.initial = 30;
  o.det.epochs = 6;
  o.round_epochs = 3;
  const std::string plain = dir + "/plain.pt";
  active_learning(model_dir(), plain, o);
  o.pretrain.codes = 200;
  o.pretrain.seed = 17;
  o.pretrain.regions = 4;
  o.pretrain.keys = 24;
  o.det.pretrain_epochs = 2;
  std::vector<std::string> stages;
  ActiveOptions seen = o;
  seen.on_stage = [&](int round, const std::string& stage, std::int64_t total) {
    stages.push_back(std::to_string(round) + " " + stage + " " + std::to_string(total));
  };
  const std::string out = dir + "/p.pt";
  EXPECT_EQ(active_learning(model_dir(), out, seen).labels_used, 60);
  EXPECT_EQ(read_samples(out + ".samples.h5").size(), 60);
  // Round 0: its labels, the pretraining targets, then 2 + 6 epochs; round 1 warm-starts.
  EXPECT_NE(std::find(stages.begin(), stages.end(), "0 pretraining targets 200"), stages.end());
  EXPECT_NE(std::find(stages.begin(), stages.end(), "0 train 8"), stages.end());
  EXPECT_NE(std::find(stages.begin(), stages.end(), "1 train 3"), stages.end());
  const MatrixXfR codes = space().box().sample(99, 0, 200);
  const Eigen::VectorXf p = CollisionDetectorNet::load(out).probabilities(codes);
  EXPECT_NE(p, CollisionDetectorNet::load(plain).probabilities(codes));
  const std::string again = dir + "/again.pt";
  active_learning(model_dir(), again, o);
  EXPECT_EQ(CollisionDetectorNet::load(again).probabilities(codes), p);
  ActiveOptions other = o;
  other.pretrain.keys = 20;
  EXPECT_THROW(active_learning(model_dir(), out, other), InvalidArgument);
}

TEST(Cli, ActiveThenTrainEvaluateDecodeTheSamples) {
  const std::string dir = temp("cli");
  const std::string m = model_dir();
  test::CmdResult h = test::run_cli("active --help");
  EXPECT_EQ(h.status, 0) << h.out;
  EXPECT_NE(h.out.find("--budget"), std::string::npos);
  const std::string common = " --threads 1 --cse-hidden 16 --cp-hidden 8 --classifier-hidden 8 --batch 8 ";
  const std::string cmd = "active --model " + m + " --budget 40 --rounds 1 --seed 2 --initial 24 "
                          "--candidates 100 --epochs 2 --json --out " + dir + "/d.pt" + common;
  auto json_lines = [](const std::string& out) {
    std::vector<nlohmann::json> lines;
    size_t at = 0;
    while (at < out.size()) {
      const size_t nl = out.find('\n', at);
      lines.push_back(nlohmann::json::parse(out.substr(at, nl - at)));
      at = nl + 1;
    }
    return lines;
  };
  test::CmdResult r = test::run_cli(cmd);
  ASSERT_EQ(r.status, 0) << r.out;
  const std::vector<nlohmann::json> lines = json_lines(r.out);
  ASSERT_EQ(lines.size(), 3u) << r.out;
  EXPECT_EQ(lines[0]["round"], 0);
  EXPECT_EQ(lines[1]["round"], 1);
  EXPECT_EQ(lines[1]["labels_used"], 40);
  EXPECT_EQ(lines[2]["labels_used"], 40);
  EXPECT_EQ(lines[2]["complete"], true);
  EXPECT_EQ(lines[2]["rounds_run"], 2);
  {
    // --calibration: held-out labels in the budget, the band printed per round (text) and
    // its file named in the summary (JSON, on the rerun: nothing computed).
    const std::string cal = "active --model " + m + " --budget 40 --rounds 1 --seed 2 --initial 16 "
                            "--candidates 100 --epochs 2 --calibration 8 --out " + dir + "/k.pt" + common;
    test::CmdResult k = test::run_cli(cal);
    ASSERT_EQ(k.status, 0) << k.out;
    EXPECT_NE(k.out.find("calibration band ["), std::string::npos) << k.out;
    EXPECT_NE(k.out.find("40 of 40 labels used"), std::string::npos) << k.out;
    k = test::run_cli(cal + " --json");
    ASSERT_EQ(k.status, 0) << k.out;
    const std::vector<nlohmann::json> kl = json_lines(k.out);
    ASSERT_EQ(kl.size(), 3u) << k.out;
    EXPECT_EQ(kl[0]["labels_used"], 24);
    EXPECT_EQ(kl[1]["calibration"]["samples"], 8);
    EXPECT_EQ(kl[1]["calibration"]["defer_confidence"], 0.0);  // the level that chose the band
    EXPECT_EQ(kl[2]["calibration"], dir + "/k.pt.calibration.h5");
    EXPECT_EQ(read_samples(dir + "/k.pt.calibration.h5").size(), 8);
    // evaluate --calibration: that file's band, applied to another file (the run's samples).
    k = test::run_cli("evaluate --model " + m + " --detector " + dir + "/k.pt --data " + dir +
                      "/k.pt.samples.h5 --all --json --calibration " + dir + "/k.pt.calibration.h5");
    ASSERT_EQ(k.status, 0) << k.out;
    const nlohmann::json ev = nlohmann::json::parse(k.out);
    EXPECT_EQ(ev["calibration"]["samples"], 8);
    EXPECT_EQ(ev["calibration"]["lo"], kl[1]["calibration"]["defer_lo"]);
    EXPECT_EQ(ev["calibration"]["hi"], kl[1]["calibration"]["defer_hi"]);
    EXPECT_EQ(ev["defer_applied"]["lo"], ev["calibration"]["lo"]);
    EXPECT_EQ(ev["defer"]["confidence"], 0.0);
    // --defer-confidence: the band chosen with Wilson budgets, reported with its level; a
    // level below 0.5 is a one-line error (evaluate and active).
    k = test::run_cli("evaluate --model " + m + " --detector " + dir + "/k.pt --data " + dir +
                      "/k.pt.samples.h5 --all --json --defer-confidence 0.9 --calibration " + dir + "/k.pt.calibration.h5");
    ASSERT_EQ(k.status, 0) << k.out;
    const nlohmann::json evc = nlohmann::json::parse(k.out);
    EXPECT_EQ(evc["defer"]["confidence"], 0.9);
    EXPECT_GE(evc["defer"]["share"].get<double>(), ev["defer"]["share"].get<double>());
    EXPECT_GE(evc["calibration"]["share"].get<double>(), ev["calibration"]["share"].get<double>());
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/k.pt --data " + dir +
                                "/k.pt.samples.h5 --all --defer-confidence 0.3");
    test::expect_one_line_error("active --model " + m + " --budget 40 --rounds 1 --seed 2 --defer-confidence 0.2 --out " +
                                dir + "/k3.pt" + common);
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/k.pt --data " + dir +
                                "/k.pt.samples.h5 --all --defer-band 0 1 --calibration " + dir +
                                "/k.pt.calibration.h5");
    test::expect_one_line_error("active --model " + m + " --budget 40 --rounds 1 --seed 2 --calibration 40 --out " +
                                dir + "/k2.pt" + common);
  }
  // Rerun of a finished run: nothing computed, the same round lines from its state.
  r = test::run_cli(cmd);
  ASSERT_EQ(r.status, 0) << r.out;
  const std::vector<nlohmann::json> again = json_lines(r.out);
  ASSERT_EQ(again.size(), 3u) << r.out;
  EXPECT_EQ(again[0], lines[0]);
  EXPECT_EQ(again[1], lines[1]);
  EXPECT_EQ(again[2]["rounds_run"], 0);
  EXPECT_EQ(again[2]["complete"], true);
  const std::string samples = dir + "/d.pt.samples.h5";
  r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/d.pt --data " + samples + " --json");
  ASSERT_EQ(r.status, 0) << r.out;
  {  // the misses by energy account for the confusion matrix's false negatives
    const nlohmann::json ev = nlohmann::json::parse(r.out);
    const nlohmann::json& mi = ev["misses"];
    EXPECT_EQ(mi["missed"], ev["confusion"][1][0]);
    EXPECT_EQ(mi["colliding"].get<long long>(), ev["confusion"][1][0].get<long long>() + ev["confusion"][1][1].get<long long>());
    long long missed = 0;
    for (const auto& b : mi["by_energy"]) missed += b["missed"].get<long long>();
    EXPECT_EQ(missed, mi["missed"].get<long long>());
  }
  r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                    "/c.pt --epochs 1 --size compact --classifier-hidden 4 --init " + dir + "/d.pt --json" + "");
  EXPECT_NE(r.status, 0);  // other widths than the init's
  EXPECT_NE(r.out.find("architecture"), std::string::npos) << r.out;
  r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                    "/c.pt --epochs 1 --size compact --json --teacher " + dir + "/d.pt");
  ASSERT_EQ(r.status, 0) << r.out;
  const nlohmann::json js = nlohmann::json::parse(r.out);
  EXPECT_EQ(js["cse_hidden"], (std::vector<int>{256, 128}));
  EXPECT_EQ(js["classifier_hidden"], (std::vector<int>{32}));
  // The settings of the run, also those the detector does not store (session-27 audit).
  EXPECT_EQ(js["size"], "compact");
  EXPECT_EQ(js["distill"], 1.0);
  EXPECT_EQ(js["batch"], DetectorNetOptions{}.batch);
  EXPECT_EQ(js["train_fraction"], DetectorNetOptions{}.train_fraction);
  EXPECT_EQ(js["total_abs"], false);
  EXPECT_EQ(js["variant"], "ours");
  EXPECT_EQ(js["activation"], "relu");
  {
    // Transfer codes of the model's box fitted to the teacher: another student than without
    // them (the same seed otherwise), and refused without a teacher.
    r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                      "/t.pt --epochs 1 --size compact --json --teacher " + dir + "/d.pt --transfer 64 "
                      "--transfer-seed 5");
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_EQ(nlohmann::json::parse(r.out)["transfer"], 64);
    const MatrixXfR codes = LatentBox::load(m).sample(5, 0, 64);
    EXPECT_NE(CollisionDetectorNet::load(dir + "/t.pt").probabilities(codes),
              CollisionDetectorNet::load(dir + "/c.pt").probabilities(codes));
    test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                                "/t2.pt --epochs 1 --transfer 64");
  }
  {
    // Pretraining on the region distances of unlabelled box codes: another detector than
    // without it (the same seed otherwise), reported in the JSON; bad options are one-line errors.
    r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                      "/p.pt --epochs 1 --size compact --json --pretrain 96 --pretrain-seed 5 "
                      "--pretrain-epochs 2 --pretrain-regions 4 --pretrain-keys 24");
    ASSERT_EQ(r.status, 0) << r.out;
    const nlohmann::json pj = nlohmann::json::parse(r.out);
    EXPECT_EQ(pj["pretrain"], 96);
    EXPECT_EQ(pj["pretrain_epochs"], 2);
    EXPECT_EQ(pj["pretrain_regions"], 4);
    EXPECT_EQ(pj["pretrain_keys"], 24);
    EXPECT_TRUE(pj["pretrain_final_mse"].is_number());
    EXPECT_GT(pj["pretrain_final_mse"].get<double>(), 0);
    r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                      "/np.pt --epochs 1 --size compact --json");
    ASSERT_EQ(r.status, 0) << r.out;
    const MatrixXfR codes = LatentBox::load(m).sample(6, 0, 64);
    EXPECT_NE(CollisionDetectorNet::load(dir + "/p.pt").probabilities(codes),
              CollisionDetectorNet::load(dir + "/np.pt").probabilities(codes));
    test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                                "/p2.pt --epochs 1 --pretrain 16 --pretrain-keys 1");
    test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                                "/p2.pt --epochs 1 --pretrain 16 --init " + dir + "/np.pt --size compact");
    // Every sample trained on: no validation figures (not the training set's), and evaluate
    // without --all refuses the missing split.
    r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                      "/all.pt --epochs 1 --size compact --train-fraction 1 --json");
    ASSERT_EQ(r.status, 0) << r.out;
    {
      const nlohmann::json aj = nlohmann::json::parse(r.out);
      EXPECT_TRUE(aj["validation"].is_null()) << r.out;
      EXPECT_EQ(aj["train_fraction"], 1.0);  // the settings are there without a validation split
      EXPECT_EQ(aj["variant"], "ours");
      EXPECT_TRUE(aj["distill"].is_null());  // no teacher
    }
    r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                      "/all.pt --epochs 1 --size compact --train-fraction 1");
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_NE(r.out.find("validation: none"), std::string::npos) << r.out;
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/all.pt --data " + samples);
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/all.pt --data " + samples + " --all --json");
    EXPECT_EQ(r.status, 0) << r.out;
  }
  {
    // Clearance labels and the clearance head end to end; the active run's codes carry none.
    r = test::run_cli("augment --model " + m + " --samples 48 --seed 9 --threads 1 --clearance "
                      "--clearance-points 40 --out " + dir + "/clr.h5 --json");
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_EQ(read_samples(dir + "/clr.h5").clearance.size(), 48);
    EXPECT_EQ(read_samples_info(dir + "/clr.h5").clearance_points, 40);
    r = test::run_cli("train-detector --model " + m + " --data " + dir + "/clr.h5 --out " + dir +
                      "/clr.pt --epochs 1 --json --clearance-weight 1" + common);
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_EQ(nlohmann::json::parse(r.out)["clearance_weight"], 1.0);
    EXPECT_TRUE(CollisionDetectorNet::load(dir + "/clr.pt").has_clearance_head());
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/clr.pt --data " + samples + " --all --json");
    EXPECT_EQ(r.status, 0) << r.out;
    test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                                "/clr2.pt --epochs 1 --clearance-weight 1");
  }
  {
    // Depth-norm targets end to end: stored with the detector, reported by evaluate; a bad
    // name is a one-line error.
    r = test::run_cli("train-detector --model " + m + " --data " + samples + " --out " + dir +
                      "/dep.pt --epochs 1 --size compact --json --pd-target depth");
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_EQ(nlohmann::json::parse(r.out)["pd_target"], "depth");
    EXPECT_EQ(CollisionDetectorNet::load(dir + "/dep.pt").pd_target(), PdTarget::Depth);
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/dep.pt --data " + samples + " --all --json");
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_EQ(nlohmann::json::parse(r.out)["pd_target"], "depth");
    test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                                "/dep2.pt --epochs 1 --pd-target sqrt");
  }
  {
    // Contact labels and the contact head end to end: augment --contacts, train-detector
    // --contact-weight (its R from the samples, stored), evaluate; samples without contact
    // types are a one-line error.
    r = test::run_cli("augment --model " + m + " --samples 48 --seed 9 --threads 1 --contacts 6 --out " + dir +
                      "/ct.h5 --json");
    ASSERT_EQ(r.status, 0) << r.out;
    r = test::run_cli("train-detector --model " + m + " --data " + dir + "/ct.h5 --out " + dir +
                      "/ct.pt --epochs 1 --json --contact-weight 0.5" + common);
    ASSERT_EQ(r.status, 0) << r.out;
    const nlohmann::json js = nlohmann::json::parse(r.out);
    EXPECT_EQ(js["contact_weight"], 0.5);
    EXPECT_EQ(js["contact_regions"], 6);
    const CollisionDetectorNet ct = CollisionDetectorNet::load(dir + "/ct.pt");
    EXPECT_EQ(ct.contact_regions(), 6);
    EXPECT_EQ(ct.predict(read_samples(dir + "/ct.h5").zall).contact_probability.cols(), 21);
    r = test::run_cli("train-detector --model " + m + " --data " + dir + "/ct.h5 --out " + dir +
                      "/ct_text.pt --epochs 1 --contact-weight 0.5" + common);
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_NE(r.out.find("contact head: 6 regions, 21 types"), std::string::npos) << r.out;
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/ct.pt --data " + samples + " --all --json");
    EXPECT_EQ(r.status, 0) << r.out;
    EXPECT_TRUE(nlohmann::json::parse(r.out)["contact_types"].is_null()) << r.out;  // no types in these samples
    // On samples with the types: per-type counts of the head against the file's own bits.
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/ct.pt --data " + dir + "/ct.h5 --all --json");
    ASSERT_EQ(r.status, 0) << r.out;
    {
      const nlohmann::json c = nlohmann::json::parse(r.out)["contact_types"];
      ASSERT_TRUE(c.is_object()) << r.out;
      EXPECT_EQ(c["regions"], 6);
      EXPECT_EQ(c["samples"], 48);
      const LabelledSamples cs = read_samples(dir + "/ct.h5");
      ASSERT_EQ(c["positives"].size(), 21u);
      std::int64_t present = 0;
      for (int t = 0; t < 21; ++t) {
        std::int64_t n = 0;
        for (Eigen::Index i = 0; i < cs.contacts.rows(); ++i) n += contact_bit(cs.contacts.row(i).data(), t);
        EXPECT_EQ(c["positives"][size_t(t)].get<std::int64_t>(), n) << t;
        EXPECT_LE(c["hits"][size_t(t)].get<std::int64_t>(), n) << t;
        EXPECT_LE(c["hits"][size_t(t)].get<std::int64_t>(), c["predicted"][size_t(t)].get<std::int64_t>()) << t;
        present += n > 0;
      }
      EXPECT_EQ(c["types_present"].get<std::int64_t>(), present);
    }
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/ct.pt --data " + dir + "/ct.h5 --all");
    ASSERT_EQ(r.status, 0) << r.out;
    EXPECT_NE(r.out.find("contact types (6 regions, 21 types"), std::string::npos) << r.out;
    test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                                "/ct2.pt --epochs 1 --contact-weight 0.5");
  }
  r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/c.pt --data " + samples + " --all --json");
  EXPECT_EQ(r.status, 0) << r.out;
  {
    // Threshold 0 calls everything colliding (no fn; accuracy = the colliding share); the
    // fn-target point misses at most that share; AUC is a probability.
    const nlohmann::json half = nlohmann::json::parse(r.out);
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/c.pt --data " + samples +
                      " --all --json --threshold 0 --fn-target 0.1");
    ASSERT_EQ(r.status, 0) << r.out;
    const nlohmann::json zero = nlohmann::json::parse(r.out);
    EXPECT_EQ(zero["fn_rate"], 0.0);
    EXPECT_DOUBLE_EQ(zero["classify"].get<double>(), zero["collision_share"].get<double>());
    EXPECT_EQ(zero["auc"], half["auc"]);
    EXPECT_GE(half["auc"].get<double>(), 0.0);
    EXPECT_LE(half["auc"].get<double>(), 1.0);
    EXPECT_EQ(zero["fn_target"], 0.1);
    EXPECT_GE(zero["fn_target_threshold"].get<double>(), half["fn_target_threshold"].get<double>());
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/c.pt --data " +
                                samples + " --all --threshold 1.5");
    // The deferral band: meets its targets, a stricter target defers at least as many codes,
    // and accuracy 1 with no fn leaves no error at all.
    const nlohmann::json& d = half["defer"];
    EXPECT_EQ(d["accuracy_target"], 0.97);
    EXPECT_GE(d["classify"].get<double>(), 0.97 - 1e-12);
    EXPECT_LE(d["fn_rate"].get<double>(), 0.02 + 1e-12);
    EXPECT_GE(d["share"].get<double>(), 0.0);
    EXPECT_LE(d["share"].get<double>(), 1.0);
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/c.pt --data " + samples +
                      " --all --json --defer-accuracy 1 --fn-target 0");
    ASSERT_EQ(r.status, 0) << r.out;
    const nlohmann::json strict = nlohmann::json::parse(r.out)["defer"];
    EXPECT_EQ(strict["classify"], 1.0);
    EXPECT_EQ(strict["fn_rate"], 0.0);
    EXPECT_GE(strict["share"].get<double>(), d["share"].get<double>());
    // A given band applied to the same samples gives back that band's figures (null: inf).
    auto end = [](const nlohmann::json& x) { return x.is_null() ? std::string("inf") : x.dump(); };
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/c.pt --data " + samples +
                      " --all --json --defer-band " + end(d["lo"]) + " " + end(d["hi"]));
    ASSERT_EQ(r.status, 0) << r.out;
    const nlohmann::json applied = nlohmann::json::parse(r.out)["defer_applied"];
    for (const char* k : {"share", "classify", "fp_rate", "fn_rate"})
      EXPECT_DOUBLE_EQ(applied[k].get<double>(), d[k].get<double>()) << k;
    EXPECT_EQ(half.count("defer_applied"), 0u);
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/c.pt --data " +
                                samples + " --all --defer-band 0.6 0.4");
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/c.pt --data " +
                                samples + " --all --defer-accuracy 2");
  }
  {
    // An ensemble of the two: one file, evaluated on every sample only.
    r = test::run_cli("ensemble --model " + m + " --out " + dir + "/e.pt " + dir + "/d.pt " + dir +
                      "/c.pt --json");
    ASSERT_EQ(r.status, 0) << r.out;
    const nlohmann::json ej = nlohmann::json::parse(r.out);
    EXPECT_EQ(ej["members"], 2);
    EXPECT_EQ(ej["flops_per_sample"].get<std::int64_t>(),
              CollisionDetectorNet::load(dir + "/d.pt").flops_per_sample() +
                  CollisionDetectorNet::load(dir + "/c.pt").flops_per_sample());
    r = test::run_cli("evaluate --model " + m + " --detector " + dir + "/e.pt --data " + samples +
                      " --all --json");
    EXPECT_EQ(r.status, 0) << r.out;
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/e.pt --data " +
                                samples + " --json");  // no held-out split
    test::expect_one_line_error("ensemble --model " + m + " --out " + dir + "/e1.pt " + dir + "/d.pt");
    test::expect_one_line_error("ensemble --model " + m + " --out " + dir + "/e2.pt " + dir +
                                "/d.pt " + dir + "/missing.pt");
  }
  // Both commands record the model the detector belongs to; evaluate refuses another's.
  EXPECT_EQ(CollisionDetectorNet::load(dir + "/c.pt").model_fingerprint(), model_fingerprint(m));
  EXPECT_EQ(CollisionDetectorNet::load(dir + "/d.pt").model_fingerprint(), model_fingerprint(m));
  {
    CollisionDetectorNet foreign = CollisionDetectorNet::load(dir + "/c.pt");
    foreign.set_model_fingerprint("fedcba9876543210");
    foreign.save(dir + "/foreign.pt");
    test::expect_one_line_error("evaluate --model " + m + " --detector " + dir + "/foreign.pt --data " +
                                samples + " --all --json");
  }
  r = test::run_cli("decode --model " + m + " --data " + samples + " --indices 30:32 --out " + dir + "/dec");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_TRUE(fs::exists(dir + "/dec/31.obj"));
  test::expect_one_line_error("active --model " + m + " --budget 10 --rounds 1 --seed 1 --out " + dir +
                              "/e.pt --strategy nope");
  test::expect_one_line_error("train-detector --model " + m + " --data " + samples + " --out " + dir +
                              "/f.pt --cse-hidden 16,x");
}

// The session-23 audit of the learning commands: outputs that would replace the user's data,
// detectors of another model as warm starts or teachers, empty option values, a diverged
// training and a round of no labels: each one line before any work, nothing written.
TEST(Cli, OutputsNeverReplaceInputsAndBadRunsWriteNothing) {
  const std::string dir = temp("cli_audit23"), m = model_dir();
  auto bytes = [](const std::string& f) {
    std::ifstream in(f, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string samples = dir + "/s.h5";
  ASSERT_EQ(test::run_cli("augment --model " + m + " --samples 48 --seed 3 --out " + samples).status, 0);
  const std::string before = bytes(samples);
  const std::string train = "train-detector --model " + m + " --data " + samples + " --epochs 1 --size compact ";
  // --out naming the data, a folder, or a file of another kind: refused, left as it was.
  test::expect_one_line_error(train + "--out " + samples, "--out = --data");
  EXPECT_EQ(bytes(samples), before);
  test::expect_one_line_error("active --model " + m + " --budget 40 --rounds 1 --seed 2 --candidates 100 --epochs 1 "
                              "--data " + samples + " --out " + samples, "active --out = --data");
  EXPECT_EQ(bytes(samples), before);
  fs::create_directories(dir + "/folder.pt");
  test::expect_one_line_error(train + "--out " + dir + "/folder.pt", "--out a folder");
  EXPECT_FALSE(fs::exists(dir + "/folder.pt.checkpoint"));
  EXPECT_FALSE(fs::exists(dir + "/folder.pt.tmp"));
  { std::ofstream(dir + "/notes.txt") << "my notes\n"; }
  test::expect_one_line_error(train + "--out " + dir + "/notes.txt", "--out a text file");
  EXPECT_EQ(bytes(dir + "/notes.txt"), "my notes\n");
  test::expect_one_line_error("merge --out " + dir + "/notes.txt " + samples, "merge --out a text file");
  EXPECT_EQ(bytes(dir + "/notes.txt"), "my notes\n");
  // An output another run is writing (its lock held here) is refused before any work, for a
  // file (train-detector, active, merge, ensemble) as for a folder (train-embedding).
  {
    const OutputLock held(dir + "/busy.pt");
    test::expect_one_line_error(train + "--out " + dir + "/busy.pt", "--out in use");
    EXPECT_NE(test::run_cli(train + "--out " + dir + "/busy.pt").out.find("in use by another run"), std::string::npos);
    test::expect_one_line_error("active --model " + m + " --budget 40 --rounds 1 --seed 2 --candidates 100 --epochs 1 "
                                "--out " + dir + "/busy.pt", "active --out in use");
    EXPECT_FALSE(fs::exists(dir + "/busy.pt.checkpoint"));
    EXPECT_FALSE(fs::exists(dir + "/busy.pt"));
  }
  // A detector of this model; then a copy of the model in other units (another fingerprint).
  ASSERT_EQ(test::run_cli(train + "--out " + dir + "/d.pt").status, 0);
  const std::string other = dir + "/model_x2";
  fs::copy(m, other, fs::copy_options::recursive);
  const TriMesh ref = read_mesh(m + "/reference.obj");
  write_obj(other + "/reference.obj", Vertices(2.0 * ref.V), ref.F);
  ASSERT_EQ(test::run_cli("augment --model " + other + " --samples 48 --seed 3 --out " + dir + "/s2.h5").status, 0);
  const std::string train2 = "train-detector --model " + other + " --data " + dir + "/s2.h5 --epochs 1 --size compact ";
  for (const std::string opt : {"--init", "--teacher"}) {
    const test::CmdResult r = test::run_cli(train2 + opt + " " + dir + "/d.pt --out " + dir + "/x.pt");
    EXPECT_NE(r.status, 0) << opt << ": " << r.out;
    EXPECT_NE(r.out.find("trained for another model"), std::string::npos) << opt << ": " << r.out;
    EXPECT_FALSE(fs::exists(dir + "/x.pt")) << opt;
  }
  test::expect_one_line_error("active --model " + other + " --budget 40 --rounds 1 --seed 2 --candidates 100 "
                              "--epochs 1 --teacher " + dir + "/d.pt --out " + dir + "/a.pt", "active --teacher");
  // An empty value (an unset shell variable) is a usage error, not 0 epochs.
  const test::CmdResult e = test::run_cli(train + "--epochs \"\" --out " + dir + "/e.pt");
  EXPECT_GT(e.status, 100) << e.out;
  EXPECT_NE(e.out.find("--epochs: expected a"), std::string::npos) << e.out;
  const test::CmdResult ev = test::run_cli("evaluate --model " + m + " --detector \"\" --data " + samples);
  EXPECT_GT(ev.status, 100) << ev.out;
  EXPECT_NE(ev.out.find("--detector: expected a value"), std::string::npos) << ev.out;
  EXPECT_FALSE(fs::exists(dir + "/e.pt"));
  // A diverged training stops with one line and writes no detector.
  const test::CmdResult dv = test::run_cli(train + "--lr 1e6 --out " + dir + "/nan.pt");
  EXPECT_EQ(dv.status, 1) << dv.out;
  EXPECT_NE(dv.out.find("not finite"), std::string::npos) << dv.out;
  EXPECT_FALSE(fs::exists(dir + "/nan.pt"));
  // A round that the budget leaves without labels: one line, not a crash.
  test::expect_one_line_error("active --model " + m + " --budget 40 --rounds 1 --initial 40 --seed 2 --epochs 1 --out " +
                                  dir + "/z.pt",
                              "active, a round of no labels");
  // Options that cannot mean what was asked: one line each.
  EXPECT_GT(test::run_cli(train + "--lr 1e300 --out " + dir + "/l.pt").status, 100);  // float overflow in libtorch
  test::expect_one_line_error(train + "--distill 0.5 --out " + dir + "/l.pt", "--distill without --teacher");
  test::expect_one_line_error("ensemble --model " + m + " --out " + dir + "/ens.pt " + dir + "/d.pt " + dir + "/d.pt",
                              "a member twice");
  EXPECT_FALSE(fs::exists(dir + "/l.pt"));
  EXPECT_FALSE(fs::exists(dir + "/ens.pt"));
  // libtorch's own errors (here an allocation of 2^40 floats) are one line, not a backtrace.
  // (Not under AddressSanitizer, whose allocator aborts on such a request or prints its own line.)
#ifndef __SANITIZE_ADDRESS__
  test::expect_one_line_error(train + "--cse-hidden 1048576,1048576 --out " + dir + "/big.pt", "huge layers");
#endif
}
