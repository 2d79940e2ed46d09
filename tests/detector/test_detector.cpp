// Stage 2 on a synthetic labelled set built in memory (no HDF5): the detector learns a known
// collision rule, training is deterministic and resumable, files round-trip, the gradient
// for the response stage is right, every variant trains and bad input gives typed errors.
#include <gtest/gtest.h>

#include "../common/synthetic_samples.h"
#include <dlfcn.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>

#include "mesh/errors.h"
#include "nn/detector.h"

using namespace lcol;
namespace fs = std::filesystem;

namespace {

// L = 6 (K = 2 domains, D = 2): domain k collides when w_k . (Z0[k], Z_k) + b > 0 and its
// energy is unit * max(0, .)^2 (tiny raw numbers, like energies in metres^2).
LabelledSamples synthetic(int M, std::uint64_t seed, double unit = 1e-5) {
  return test::synthetic_samples(M, seed, 2, [](int k) {
    return k == 0 ? std::array<double, 3>{1.0, 0.7, -0.5} : std::array<double, 3>{-0.6, 0.9, 0.8};
  }, -0.6, unit);
}

DetectorNetOptions small_options() {
  DetectorNetOptions o;
  o.cse_hidden = {64, 32, 32};
  o.cp_hidden = {64, 32, 32, 16};
  o.classifier_hidden = {16, 16};
  o.epochs = 3;
  return o;
}

struct TempDir {
  fs::path p;
  TempDir() {
    p = fs::temp_directory_path() / ("lcol_detector_" + std::to_string(getpid()) + "_" +
                                     std::to_string(std::rand()));
    fs::create_directories(p);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(p, ec);
  }
  std::string file(const std::string& n) const { return (p / n).string(); }
};

bool same_prediction(const DetectorPrediction& a, const DetectorPrediction& b) {
  return a.probability == b.probability && a.energy == b.energy &&
         a.domain_energy == b.domain_energy;
}

struct Interrupt {};

// Trains with a checkpoint and interrupts the run after `epoch` (the checkpoint stays).
void interrupt_after_epoch(const LabelledSamples& s, const DetectorNetOptions& o,
                           const std::string& ck, int epoch) {
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, o, ck,
                                           [epoch](const DetectorProgress& p) {
                                             if (p.epoch == epoch) throw Interrupt{};
                                           }),
               Interrupt);
}

}  // namespace

TEST(Detector, LearnsSyntheticCollisionRule) {
  const LabelledSamples s = synthetic(2000, 1);
  DetectorNetOptions o;
  o.cse_hidden = {128, 64, 64};
  o.cp_hidden = {128, 64, 64, 32};
  o.classifier_hidden = {32, 32};
  o.epochs = 15;
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<double> val_acc;
  const CollisionDetectorNet net = CollisionDetectorNet::train(
      s, 2, o, "", [&](const DetectorProgress& p) { val_acc.push_back(p.val_accuracy); });
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(val_acc.size(), 15u);
  EXPECT_EQ(net.validation_indices().size(), 600u);
  EXPECT_EQ(net.train_indices().size(), 1400u);
  const DetectorEvaluation ev = evaluate(net, s, net.validation_indices());
  // evaluate_validation is that split; evaluating every row counts all 2000.
  const std::optional<DetectorEvaluation> val = evaluate_validation(net, s);
  ASSERT_TRUE(val.has_value());
  EXPECT_EQ(val->samples, 600);
  EXPECT_EQ(val->confusion, ev.confusion);
  EXPECT_EQ(evaluate(net, s).samples, 2000);
  // The miss profile accounts for every false negative of the confusion matrix.
  EXPECT_EQ(ev.misses.colliding, ev.confusion[1][0] + ev.confusion[1][1]);
  EXPECT_EQ(ev.misses.missed, ev.confusion[1][0]);
  ASSERT_EQ(ev.misses.bins.size(), 4u);
  for (size_t b = 1; b < 4; ++b) EXPECT_LE(ev.misses.bins[b - 1].energy_hi, ev.misses.bins[b].energy_lo);
  // Baseline for the energy: predicting the mean normalised energy.
  double mean = 0, var = 0;
  for (auto i : net.validation_indices()) mean += s.energy[i] / net.energy_scale();
  mean /= double(ev.samples);
  for (auto i : net.validation_indices()) var += std::pow(s.energy[i] / net.energy_scale() - mean, 2);
  var /= double(ev.samples);
  std::printf("synthetic (2000 samples, 15 epochs, %.1f s): classify %.3f fp %.3f fn %.3f "
              "collision_share %.3f rank %.4f rank_accuracy %.3f mse_norm %.4f (variance %.4f) "
              "mse %.3g domain_mse_norm %.4f alpha %.3f scale %.3g\n",
              secs, ev.classify, ev.fp_rate, ev.fn_rate, ev.collision_share, ev.rank,
              ev.rank_accuracy, ev.mse_norm, var, ev.mse, ev.domain_mse_norm, net.rank_alpha(),
              net.energy_scale());
  EXPECT_GT(ev.classify, 0.9);
  EXPECT_GT(ev.rank_accuracy, 0.75);
  EXPECT_LT(ev.mse_norm, 0.5 * var);
  EXPECT_NEAR(ev.mse, ev.mse_norm * net.energy_scale() * net.energy_scale(), 1e-6 * ev.mse);
  EXPECT_GT(ev.collision_share, 0.2);
  EXPECT_LT(ev.collision_share, 0.6);
  const auto& c = ev.confusion;
  EXPECT_EQ(c[0][0] + c[0][1] + c[1][0] + c[1][1], ev.samples);
  EXPECT_NEAR(ev.classify, double(c[0][0] + c[1][1]) / double(ev.samples), 1e-12);
  EXPECT_NEAR(ev.fp_rate, double(c[0][1]) / double(c[0][0] + c[0][1]), 1e-12);
  // The batch and the single-code paths agree.
  const Eigen::VectorXf p = net.probabilities(s.zall.topRows(20));
  for (int i = 0; i < 20; ++i) EXPECT_NEAR(p[i], net.probability(s.zall.row(i).data()), 1e-6);
}

TEST(Detector, SameSeedSameWeights) {
  const LabelledSamples s = synthetic(300, 2);
  DetectorNetOptions o = small_options();
  const CollisionDetectorNet a = CollisionDetectorNet::train(s, 2, o);
  const CollisionDetectorNet b = CollisionDetectorNet::train(s, 2, o);
  EXPECT_TRUE(same_prediction(a.predict(s.zall), b.predict(s.zall)));
  EXPECT_EQ(a.validation_indices(), b.validation_indices());
  // Identical files (the archive records its file name: same name, two folders).
  TempDir da, db;
  a.save(da.file("d.pt"));
  b.save(db.file("d.pt"));
  std::ifstream fa(da.file("d.pt"), std::ios::binary), fb(db.file("d.pt"), std::ios::binary);
  const std::string ba((std::istreambuf_iterator<char>(fa)), {}), bb((std::istreambuf_iterator<char>(fb)), {});
  EXPECT_EQ(ba, bb);
  o.seed = 1;
  const CollisionDetectorNet c = CollisionDetectorNet::train(s, 2, o);
  EXPECT_FALSE(same_prediction(a.predict(s.zall), c.predict(s.zall)));
  EXPECT_NE(a.validation_indices(), c.validation_indices());
}

TEST(Detector, ResumeAfterInterruptionIsExact) {
  const LabelledSamples s = synthetic(300, 3);
  DetectorNetOptions o = small_options();
  o.epochs = 4;
  const CollisionDetectorNet ref = CollisionDetectorNet::train(s, 2, o);
  TempDir d;
  const std::string ck = d.file("ck.pt");
  interrupt_after_epoch(s, o, ck, 2);
  ASSERT_TRUE(fs::exists(ck));
  EXPECT_FALSE(fs::exists(ck + ".tmp"));
  std::vector<int> epochs;
  const CollisionDetectorNet res = CollisionDetectorNet::train(
      s, 2, o, ck, [&](const DetectorProgress& p) { epochs.push_back(p.epoch); });
  EXPECT_EQ(epochs, (std::vector<int>{3, 4}));
  EXPECT_TRUE(same_prediction(ref.predict(s.zall), res.predict(s.zall)));
  // A checkpoint of other options is refused.
  DetectorNetOptions o2 = o;
  o2.seed = 5;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, o2, ck), Error);
  // ... and of other data.
  const LabelledSamples s2 = synthetic(300, 4);
  EXPECT_THROW(CollisionDetectorNet::train(s2, 2, o, ck), Error);
}

// The cosine schedule is a function of the step: with one full batch per epoch and a final
// factor 0, the second (last) step has rate 0 and changes nothing, so two epochs equal one
// epoch at the constant rate (whose single step has the full rate). A third epoch at a
// nonzero final rate does change the weights.
TEST(Detector, CosineScheduleEndsAtTheFinalRate) {
  const LabelledSamples s = synthetic(200, 11);
  DetectorNetOptions one = small_options();
  one.batch = 1000;  // > the 140 training samples: one step per epoch
  one.epochs = 1;
  DetectorNetOptions two = one;
  two.epochs = 2;
  two.lr_final = 0;
  const CollisionDetectorNet a = CollisionDetectorNet::train(s, 2, one);
  const CollisionDetectorNet b = CollisionDetectorNet::train(s, 2, two);
  EXPECT_TRUE(same_prediction(a.predict(s.zall), b.predict(s.zall)));
  DetectorNetOptions two_half = two;
  two_half.lr_final = 0.5;
  const CollisionDetectorNet c = CollisionDetectorNet::train(s, 2, two_half);
  EXPECT_FALSE(same_prediction(a.predict(s.zall), c.predict(s.zall)));
  // lr_final = 1 is the constant schedule of the default options, bit for bit.
  DetectorNetOptions flat = small_options(), flat1 = flat;
  flat1.lr_final = 1;
  EXPECT_TRUE(same_prediction(CollisionDetectorNet::train(s, 2, flat).predict(s.zall),
                              CollisionDetectorNet::train(s, 2, flat1).predict(s.zall)));
}

// Decoupled weight decay pulls every parameter towards zero by lr * decay per step: with
// lr * decay = 0.2 the weights shrink by 0.8 per step (~0.8^40 over 40 steps) while Adam's
// steps add at most ~lr each, so the network ends near a constant function: the spread of its
// energies over the samples collapses against the same run without decay.
TEST(Detector, WeightDecayShrinksTheWeightsAndResumesExactly) {
  const LabelledSamples s = synthetic(300, 12);
  {
    DetectorNetOptions o = small_options();
    o.epochs = 6;
    DetectorNetOptions heavy = o;
    heavy.weight_decay = 200;
    auto spread = [&](const CollisionDetectorNet& n) {
      const Eigen::VectorXd e = n.predict(s.zall).energy / n.energy_scale();
      return std::sqrt((e.array() - e.mean()).square().mean());
    };
    const double free_spread = spread(CollisionDetectorNet::train(s, 2, o));
    const double decayed_spread = spread(CollisionDetectorNet::train(s, 2, heavy));
    EXPECT_GT(free_spread, 0.05);
    EXPECT_LT(decayed_spread, 0.02 * free_spread) << free_spread;
  }
  DetectorNetOptions o = small_options();
  o.epochs = 4;
  o.lr_final = 0.1;
  o.weight_decay = 0.5;
  const CollisionDetectorNet ref = CollisionDetectorNet::train(s, 2, o);
  DetectorNetOptions none = o;
  none.weight_decay = 0;
  const CollisionDetectorNet plain = CollisionDetectorNet::train(s, 2, none);
  EXPECT_FALSE(same_prediction(ref.predict(s.zall), plain.predict(s.zall)));
  // Interrupted after epoch 2 and resumed: the schedule and AdamW's state continue exactly.
  TempDir d;
  const std::string ck = d.file("ck.pt");
  interrupt_after_epoch(s, o, ck, 2);
  const CollisionDetectorNet res = CollisionDetectorNet::train(s, 2, o, ck);
  EXPECT_TRUE(same_prediction(ref.predict(s.zall), res.predict(s.zall)));
  // The checkpoint records the schedule and the decay: other values are refused.
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, none, ck), Error);
  DetectorNetOptions other_final = o;
  other_final.lr_final = 0.2;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, other_final, ck), Error);
  // Saved with the detector.
  ref.save(d.file("wd.pt"));
  const CollisionDetectorNet back = CollisionDetectorNet::load(d.file("wd.pt"), 6, 2);
  EXPECT_EQ(back.options().lr_final, 0.1);
  EXPECT_EQ(back.options().weight_decay, 0.5);
  EXPECT_TRUE(same_prediction(ref.predict(s.zall), back.predict(s.zall)));
}

TEST(Detector, SaveLoadRoundTrip) {
  const LabelledSamples s = synthetic(300, 5);
  TempDir d;
  for (DetectorVariant v : {DetectorVariant::Ours, DetectorVariant::ND}) {
    DetectorNetOptions o = small_options();
    o.variant = v;
    o.activation = Activation::SiLU;
    o.epochs = 2;
    const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, o);
    const std::string f = d.file("det_" + to_string(v) + ".pt");
    net.save(f);
    EXPECT_FALSE(fs::exists(f + ".tmp"));
    const CollisionDetectorNet back = CollisionDetectorNet::load(f, 6, 2);
    EXPECT_TRUE(same_prediction(net.predict(s.zall), back.predict(s.zall)));
    EXPECT_EQ(back.variant(), v);
    EXPECT_EQ(back.activation(), Activation::SiLU);
    EXPECT_EQ(back.options().cse_hidden, o.cse_hidden);
    EXPECT_EQ(back.options().cp_hidden, o.cp_hidden);
    EXPECT_EQ(back.options().classifier_hidden, o.classifier_hidden);
    EXPECT_EQ(back.validation_indices(), net.validation_indices());
    EXPECT_EQ(back.train_indices(), net.train_indices());
    EXPECT_EQ(back.trained_samples(), 300);
    EXPECT_EQ(back.energy_scale(), net.energy_scale());
    EXPECT_EQ(back.rank_alpha(), net.rank_alpha());
    const DetectorEvaluation e1 = evaluate(net, s), e2 = evaluate(back, s);
    EXPECT_EQ(e1.mse, e2.mse);
    EXPECT_EQ(e1.confusion, e2.confusion);
    EXPECT_THROW(CollisionDetectorNet::load(f, 7), TopologyError);
    EXPECT_THROW(CollisionDetectorNet::load(f, 6, 3), TopologyError);
    if (v == DetectorVariant::ND) {
      EXPECT_EQ(back.predict(s.zall).domain_energy.cols(), 0);
    }
  }
  EXPECT_THROW(CollisionDetectorNet::load(d.file("missing.pt")), IoError);
  {
    std::ofstream(d.file("junk.pt")) << "not a detector";
  }
  EXPECT_THROW(CollisionDetectorNet::load(d.file("junk.pt")), Error);
}

// A detector file with damaged bytes inside a weight record is refused (libtorch itself
// reads it and answers wrong: the session-23 audit); one saved twice is byte-identical, and
// saving no longer depends on the file's name.
TEST(Detector, DamagedArchivesAreRefused) {
  const LabelledSamples s = synthetic(200, 6);
  TempDir d;
  DetectorNetOptions o = small_options();
  o.epochs = 1;
  const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, o);
  net.save(d.file("a.pt"));
  net.save(d.file("b.pt"));
  auto bytes = [](const std::string& f) {
    std::ifstream in(f, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  std::string b = bytes(d.file("a.pt"));
  ASSERT_EQ(b, bytes(d.file("b.pt")));
  ASSERT_GT(b.size(), 4096u);
  // Flip bytes in the middle of the largest record (a weight tensor; not a zip header).
  const size_t at = b.size() / 2;
  for (size_t k = 0; k < 64; ++k) b[at + k] = char(~b[at + k]);
  { std::ofstream(d.file("bad.pt"), std::ios::binary) << b; }
  try {
    CollisionDetectorNet::load(d.file("bad.pt"), 6, 2);
    ADD_FAILURE() << "a damaged detector was loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("CRC mismatch"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find('\n'), std::string::npos) << e.what();
  }
  // Truncated: an error too (libtorch's own, or the record check's).
  { std::ofstream(d.file("cut.pt"), std::ios::binary) << bytes(d.file("a.pt")).substr(0, b.size() / 3); }
  EXPECT_THROW(CollisionDetectorNet::load(d.file("cut.pt"), 6, 2), Error);
  EXPECT_NO_THROW(CollisionDetectorNet::load(d.file("a.pt"), 6, 2));
}

// Depth targets: the networks regress sqrt of the domain energies (their sum as the total) in
// units of the mean depth sum of the colliding training samples; predict() returns energies.
TEST(Detector, DepthTargetRegressesDepthNormsAndRoundTrips) {
  const LabelledSamples s = synthetic(2000, 1);
  EXPECT_EQ(parse_pd_target("depth"), PdTarget::Depth);
  EXPECT_EQ(to_string(PdTarget::Energy), "energy");
  EXPECT_THROW(parse_pd_target("sqrt"), InvalidArgument);
  DetectorNetOptions o;
  o.cse_hidden = {128, 64, 64};
  o.cp_hidden = {128, 64, 64, 32};
  o.classifier_hidden = {32, 32};
  o.epochs = 15;
  o.activation = Activation::SiLU;
  o.pd_target = PdTarget::Depth;
  const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, o);
  EXPECT_EQ(net.pd_target(), PdTarget::Depth);
  // The unit: the mean over colliding training samples of sum_k sqrt(e_k).
  double sum = 0;
  int n = 0;
  for (auto i : net.train_indices())
    if (s.colliding[i]) sum += std::sqrt(double(s.domain_energy(i, 0))) + std::sqrt(double(s.domain_energy(i, 1))), ++n;
  ASSERT_GT(n, 0);
  EXPECT_NEAR(net.depth_scale(), sum / n, 1e-6 * sum / n);
  EXPECT_DOUBLE_EQ(net.energy_scale(), net.depth_scale() * net.depth_scale());
  // Energies out: non-negative per domain, the total their sum; the depth norms are learned.
  const DetectorPrediction p = net.predict(s.zall);
  ASSERT_EQ(p.domain_energy.cols(), 2);
  double se = 0, var = 0, mean = 0;
  std::vector<double> truth;
  for (auto i : net.validation_indices())
    for (int k = 0; k < 2; ++k) truth.push_back(std::sqrt(double(s.domain_energy(i, k))) / net.depth_scale());
  for (double t : truth) mean += t / double(truth.size());
  size_t j = 0;
  for (auto i : net.validation_indices())
    for (int k = 0; k < 2; ++k, ++j) {
      const double d = std::sqrt(double(p.domain_energy(i, k))) / net.depth_scale();
      se += (d - truth[j]) * (d - truth[j]), var += (truth[j] - mean) * (truth[j] - mean);
    }
  for (Eigen::Index i = 0; i < s.zall.rows(); ++i) {
    EXPECT_GE(p.domain_energy.row(i).minCoeff(), 0.f);
    EXPECT_NEAR(p.energy[i], double(p.domain_energy(i, 0)) + double(p.domain_energy(i, 1)), 1e-6 * (p.energy[i] + 1e-12));
  }
  std::printf("depth target: depth mse %.4f of variance %.4f\n", se / double(truth.size()), var / double(truth.size()));
  EXPECT_LT(se, 0.05 * var);
  const DetectorEvaluation ev = evaluate(net, s, net.validation_indices());
  EXPECT_GT(ev.classify, 0.9);
  EXPECT_GT(ev.rank_accuracy, 0.75);
  EXPECT_NEAR(ev.mse, ev.mse_norm * net.energy_scale() * net.energy_scale(), 1e-6 * ev.mse);
  // The file keeps the target (and an energy detector's file keeps its own).
  TempDir d;
  net.save(d.file("depth.pt"));
  const CollisionDetectorNet back = CollisionDetectorNet::load(d.file("depth.pt"), 6, 2);
  EXPECT_EQ(back.pd_target(), PdTarget::Depth);
  EXPECT_EQ(back.depth_scale(), net.depth_scale());
  EXPECT_TRUE(same_prediction(p, back.predict(s.zall)));
  DetectorNetOptions oe = o;
  oe.pd_target = PdTarget::Energy;
  oe.epochs = 1;
  const CollisionDetectorNet energy = CollisionDetectorNet::train(s, 2, oe);
  EXPECT_EQ(energy.pd_target(), PdTarget::Energy);
  energy.save(d.file("energy.pt"));
  EXPECT_EQ(CollisionDetectorNet::load(d.file("energy.pt")).pd_target(), PdTarget::Energy);
  // Warm starts and ensembles do not mix the two targets.
  oe.init = d.file("depth.pt");
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, oe), InvalidArgument);
  std::vector<CollisionDetectorNet> mixed;
  mixed.push_back(CollisionDetectorNet::load(d.file("depth.pt")));
  mixed.push_back(CollisionDetectorNet::load(d.file("energy.pt")));
  EXPECT_THROW(CollisionDetectorNet::ensemble(std::move(mixed)), InvalidArgument);
  // A warm start of the same target reproduces the init with 0 epochs.
  DetectorNetOptions ow = o;
  ow.init = d.file("depth.pt");
  ow.epochs = 0;
  EXPECT_TRUE(same_prediction(CollisionDetectorNet::train(s, 2, ow).predict(s.zall), p));
}

TEST(Detector, GradientMatchesFiniteDifferences) {
  const LabelledSamples s = synthetic(300, 6);
  for (Activation a : {Activation::Softplus, Activation::SiLU}) {
    DetectorNetOptions o = small_options();
    o.activation = a;
    const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, o);
    for (int r = 0; r < 5; ++r) {
      Eigen::VectorXf z = s.zall.row(r).transpose();
      std::vector<float> g(6);
      const double p = net.probability_and_gradient(z.data(), g.data());
      EXPECT_NEAR(p, net.probability(z.data()), 1e-6);
      const float h = 1e-2f;
      for (int j = 0; j < 6; ++j) {
        Eigen::VectorXf zp = z, zm = z;
        zp[j] += h, zm[j] -= h;
        const double fd = (double(net.probability(zp.data())) - double(net.probability(zm.data()))) / (2.0 * h);
        EXPECT_NEAR(g[j], fd, 2e-4 + 2e-2 * std::fabs(fd)) << to_string(a) << " row " << r << " dim " << j;
      }
    }
  }
}

TEST(Detector, AllVariantsTrain) {
  const LabelledSamples s = synthetic(1000, 7);
  for (const char* name : {"ours", "entropy+pd", "entropy+rank", "entropy", "nd"}) {
    DetectorNetOptions o = small_options();
    o.variant = parse_detector_variant(name);
    o.epochs = 10;
    EXPECT_EQ(to_string(o.variant), name);
    double last = NAN;
    const CollisionDetectorNet net =
        CollisionDetectorNet::train(s, 2, o, "", [&](const DetectorProgress& p) { last = p.loss; });
    EXPECT_TRUE(std::isfinite(last)) << name;
    const DetectorEvaluation ev = evaluate(net, s, net.validation_indices());
    std::printf("variant %-12s classify %.3f rank_accuracy %.3f mse_norm %.4f\n", name,
                ev.classify, ev.rank_accuracy, ev.mse_norm);
    EXPECT_GT(ev.classify, 0.85) << name;
  }
}

TEST(Detector, BadInputsAreTypedErrors) {
  LabelledSamples s = synthetic(100, 8);
  const DetectorNetOptions o = small_options();
  EXPECT_THROW(CollisionDetectorNet::train(s, 4, o), InvalidArgument);  // 6 != 4 (1 + D)
  EXPECT_THROW(CollisionDetectorNet::train(s, 3, o), InvalidArgument);  // domain_energy has 2
  {
    LabelledSamples t = s;
    t.energy.conservativeResize(99);
    EXPECT_THROW(CollisionDetectorNet::train(t, 2, o), InvalidArgument);
  }
  {
    LabelledSamples t = s;
    t.zall(3, 2) = NAN;
    EXPECT_THROW(CollisionDetectorNet::train(t, 2, o), InvalidArgument);
  }
  {
    DetectorNetOptions b = o;
    b.batch = 0;
    EXPECT_THROW(CollisionDetectorNet::train(s, 2, b), InvalidArgument);
  }
  for (double bad : {-0.1, 1.5, double(NAN)}) {
    DetectorNetOptions b = o;
    b.lr_final = bad;
    EXPECT_THROW(CollisionDetectorNet::train(s, 2, b), InvalidArgument) << bad;
  }
  for (double bad : {-1e-3, double(INFINITY), double(NAN)}) {
    DetectorNetOptions b = o;
    b.weight_decay = bad;
    EXPECT_THROW(CollisionDetectorNet::train(s, 2, b), InvalidArgument) << bad;
  }
  EXPECT_THROW(parse_detector_variant("best"), InvalidArgument);
  EXPECT_THROW(parse_activation("tanh"), InvalidArgument);
  DetectorNetOptions one = o;
  one.epochs = 1;
  const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, one);
  EXPECT_THROW(net.probabilities(MatrixXfR::Zero(3, 5)), InvalidArgument);
  EXPECT_THROW(net.predict(MatrixXfR::Zero(3, 7)), InvalidArgument);
  LabelledSamples wide = synthetic(10, 9);
  wide.zall.conservativeResize(10, 8);
  EXPECT_THROW(evaluate(net, wide), InvalidArgument);
  EXPECT_THROW(evaluate(net, s, std::vector<std::int64_t>{0, 100}), InvalidArgument);
  EXPECT_THROW(evaluate(net, s, std::vector<std::int64_t>{-1}), InvalidArgument);
  // An empty index list is refused, never read as every row (the training set of a detector
  // without a validation split must not pass for one); evaluate_validation says there is none.
  EXPECT_THROW(evaluate(net, s, std::vector<std::int64_t>{}), InvalidArgument);
  DetectorNetOptions all = one;
  all.train_fraction = 1;
  const CollisionDetectorNet every = CollisionDetectorNet::train(s, 2, all);
  EXPECT_TRUE(every.validation_indices().empty());
  EXPECT_FALSE(evaluate_validation(every, s).has_value());
  EXPECT_EQ(evaluate(every, s).samples, s.size());
}

// Inference cost at SCAPE sizes (L = 50, K = 10, the paper's layer widths), batch of 500.
// Printed, not asserted (timings depend on the machine).
TEST(Detector, InferenceTimeScapeSizes) {
  const int K = 10, D = 4, L = K * (1 + D);
  LabelledSamples s;
  s.zall = MatrixXfR::Random(500, L);
  s.domain_energy = MatrixXfR::Zero(500, K);
  s.energy = Eigen::VectorXd::Zero(500);
  s.pairs = Eigen::VectorXi::Zero(500);
  s.colliding = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Zero(500);
  for (int i = 0; i < 500; i += 3) s.energy[i] = 1e-6, s.domain_energy(i, i % K) = 1e-6f, s.colliding[i] = 1;
  DetectorNetOptions o;  // paper widths
  o.epochs = 0;       // untrained weights cost the same
  const CollisionDetectorNet net = CollisionDetectorNet::train(s, K, o);
  set_detector_threads(1);
  net.predict(s.zall);
  std::vector<double> t;
  for (int r = 0; r < 5; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    const DetectorPrediction p = net.predict(s.zall);
    t.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    ASSERT_EQ(p.probability.size(), 500);
  }
  std::sort(t.begin(), t.end());
  std::vector<float> g(L);
  const auto t1 = std::chrono::steady_clock::now();
  for (int r = 0; r < 20; ++r) net.probability_and_gradient(s.zall.row(r).data(), g.data());
  const double tg = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count() / 20;
  std::printf("inference L=50 K=10, batch 500, 1 thread: %.2f ms per batch, %.1f us per sample; "
              "probability_and_gradient %.2f ms per code\n",
              1e3 * t[2], 1e6 * t[2] / 500, 1e3 * tg);
}

// The threshold, AUC and fn-target figures against brute force over every pair and every
// candidate threshold, with many ties (probabilities on a coarse grid).
// The deferral band (cascade with the exact detector) against brute force over every band
// [lo, hi) of the data's values and +infinity: it defers the fewest samples among the bands
// that meet both targets, and its reported figures are those of the band it names.
// Contact type figures on a hand-made case: R = 2 (types (0,0), (0,1), (1,1) = bits 0, 1, 2).
TEST(Metrics, ContactTypeStatsCountPerTypeAndExactSets) {
  MatrixXfR p(4, 3);
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(4, 1);
  p << 0.9f, 0.1f, 0.2f,  // predicted {0}, has {0}: exact
      0.6f, 0.7f, 0.1f,   // predicted {0, 1}, has {1}: a false type
      0.1f, 0.2f, 0.3f,   // predicted {}, has {2}: a missed type
      0.5f, 0.0f, 0.0f;   // predicted {0} (p = threshold counts), has {}: a false type
  c << 1, 2, 4, 0;
  const ContactTypeStats s = contact_type_stats(p, c, 2, 0.5);
  EXPECT_EQ(s.regions, 2);
  EXPECT_EQ(s.samples, 4);
  EXPECT_EQ(s.positives, (std::vector<std::int64_t>{1, 1, 1}));
  EXPECT_EQ(s.predicted, (std::vector<std::int64_t>{3, 1, 0}));
  EXPECT_EQ(s.hits, (std::vector<std::int64_t>{1, 1, 0}));
  EXPECT_EQ(s.types_present, 3);
  EXPECT_DOUBLE_EQ(s.recall, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.precision, 2.0 / 4.0);
  EXPECT_DOUBLE_EQ(s.exact_sets, 1.0 / 4.0);
  EXPECT_DOUBLE_EQ(s.exact_sets_colliding, 1.0 / 3.0);
  // A stricter threshold: only 0.9 and 0.7 are types.
  const ContactTypeStats h = contact_type_stats(p, c, 2, 0.65);
  EXPECT_EQ(h.predicted, (std::vector<std::int64_t>{1, 1, 0}));
  EXPECT_DOUBLE_EQ(h.precision, 1.0);
  EXPECT_DOUBLE_EQ(h.exact_sets, 3.0 / 4.0);
  // No types at all: recall and precision are undefined.
  const ContactTypeStats z = contact_type_stats(MatrixXfR::Zero(2, 3),
                                                Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic,
                                                              Eigen::RowMajor>::Zero(2, 1), 2, 0.5);
  EXPECT_TRUE(std::isnan(z.recall));
  EXPECT_TRUE(std::isnan(z.precision));
  EXPECT_TRUE(std::isnan(z.exact_sets_colliding));
  EXPECT_DOUBLE_EQ(z.exact_sets, 1.0);
  EXPECT_THROW(contact_type_stats(p, c, 3, 0.5), InvalidArgument);    // 6 types, 1 byte
  EXPECT_THROW(contact_type_stats(p, c.topRows(3), 2, 0.5), InvalidArgument);
  EXPECT_THROW(contact_type_stats(p, c, 0, 0.5), InvalidArgument);
  EXPECT_THROW(contact_type_stats(p, c, 2, 1.5), InvalidArgument);
}

TEST(Metrics, MissProfileCountsFalseNegativesByEnergyQuartile) {
  // 8 colliding samples (energies 1..8, given out of order) and 2 free ones; threshold 0.5.
  // Sorted by energy the colliding ones are missed (p < 0.5) at energies 1, 2, 3 and 6.
  Eigen::VectorXf p(10);
  Eigen::VectorXd e(10);
  Eigen::VectorXi np(10);
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> y(10);
  //    energy:  3    8    1    0 (free)  6    2    4    5    7    0 (free)
  p << 0.1f, 0.9f, 0.2f, 0.9f, 0.4f, 0.49f, 0.5f, 0.8f, 0.7f, 0.1f;
  e << 9, 64, 1, 0, 36, 4, 16, 25, 49, 0;  // squared depths: depth norms 3, 8, 1, 6, 2, 4, 5, 7
  np << 2, 5, 1, 0, 3, 1, 1, 2, 4, 0;
  y << 1, 1, 1, 0, 1, 1, 1, 1, 1, 0;
  const MissProfile m = miss_profile(p, y, e, np, 0.5, 4);
  ASSERT_EQ(m.bins.size(), 4u);
  EXPECT_EQ(m.colliding, 8);
  EXPECT_EQ(m.missed, 4);
  const double lo[4] = {1, 9, 25, 49}, hi[4] = {4, 16, 36, 64};
  const std::int64_t missed[4] = {2, 1, 1, 0};
  for (int b = 0; b < 4; ++b) {
    EXPECT_EQ(m.bins[size_t(b)].colliding, 2) << b;
    EXPECT_DOUBLE_EQ(m.bins[size_t(b)].energy_lo, lo[b]) << b;
    EXPECT_DOUBLE_EQ(m.bins[size_t(b)].energy_hi, hi[b]) << b;
    EXPECT_EQ(m.bins[size_t(b)].missed, missed[b]) << b;
    EXPECT_DOUBLE_EQ(m.bins[size_t(b)].fn_rate, missed[b] / 2.0) << b;
  }
  EXPECT_DOUBLE_EQ(m.depth_median, 4.5);         // of 1..8
  EXPECT_DOUBLE_EQ(m.missed_depth_median, 2.5);  // of 1, 2, 3, 6
  EXPECT_DOUBLE_EQ(m.missed_depth_max, 6.0);
  EXPECT_DOUBLE_EQ(m.missed_single_pair, 0.5);   // energies 1 and 4 (depths 1, 2) have one pair
  // 3 bins of 8: groups of 2, 3, 3 (floor(b P / bins)); a bin per sample when bins > P.
  const MissProfile m3 = miss_profile(p, y, e, np, 0.5, 3);
  ASSERT_EQ(m3.bins.size(), 3u);
  EXPECT_EQ(m3.bins[0].colliding, 2);
  EXPECT_EQ(m3.bins[1].colliding, 3);
  EXPECT_EQ(m3.bins[2].colliding, 3);
  EXPECT_EQ(miss_profile(p, y, e, np, 0.5, 20).bins.size(), 8u);
  // Threshold 0: nothing missed (NaN depths of the misses); no colliding sample: no bins.
  const MissProfile none = miss_profile(p, y, e, np, 0.0, 4);
  EXPECT_EQ(none.missed, 0);
  EXPECT_TRUE(std::isnan(none.missed_depth_max));
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> free = y;
  free.setZero();
  EXPECT_TRUE(miss_profile(p, free, e, np, 0.5, 4).bins.empty());
  // Bad input.
  EXPECT_THROW(miss_profile(p, y, e, np, 0.5, 0), InvalidArgument);
  EXPECT_THROW(miss_profile(p, y, e.head(9), np, 0.5, 4), InvalidArgument);
  Eigen::VectorXd bad = e;
  bad[0] = -1;
  EXPECT_THROW(miss_profile(p, y, bad, np, 0.5, 4), InvalidArgument);
  bad[0] = NAN;
  EXPECT_THROW(miss_profile(p, y, bad, np, 0.5, 4), InvalidArgument);
}

// error_budget: k <= rate n without a confidence level; with one, the largest k whose Wilson
// upper bound is within the rate (values from the formula at the 90% quantile z = 1.2816).
TEST(Metrics, ErrorBudgetPointAndWilson) {
  EXPECT_EQ(error_budget(100, 0.03), 3);
  EXPECT_EQ(error_budget(1000, 0.03), 30);
  EXPECT_EQ(error_budget(7, 1.0), 7);
  EXPECT_EQ(error_budget(0, 0.5, 0.9), 0);
  EXPECT_EQ(error_budget(100, 0.03, 0.9), 0);  // even 1 error of 100: bound 3.28% > 3%
  EXPECT_EQ(error_budget(10, 0.03, 0.9), 0);
  EXPECT_EQ(error_budget(1000, 0.03, 0.9), 23);
  EXPECT_EQ(error_budget(5000, 0.03, 0.9), 134);
  EXPECT_EQ(error_budget(20000, 0.02, 0.9), 374);
  EXPECT_NEAR(double(error_budget(20000, 0.02, 0.5)), 400, 1);  // z = 0: the point budget
  for (std::int64_t n : {1, 50, 999, 123456})  // never above the point budget; grows with n
    EXPECT_LE(error_budget(n, 0.05, 0.95), error_budget(n, 0.05));
  EXPECT_LE(error_budget(5000, 0.03, 0.95), error_budget(5000, 0.03, 0.9));
  EXPECT_THROW(error_budget(10, 1.5), InvalidArgument);
  EXPECT_THROW(error_budget(10, 0.1, 1.0), InvalidArgument);
  EXPECT_THROW(error_budget(10, 0.1, -0.1), InvalidArgument);
  EXPECT_THROW(error_budget(10, 0.1, 0.3), InvalidArgument);  // below 0.5: looser than no margin
  DetectorEvaluation ev;  // the band's level is refused the same way
  EXPECT_THROW(classification_metrics(Eigen::VectorXf::Constant(4, 0.5f),
                                      Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Ones(4), 0.5, 0.02, ev, 0.97, 0.3),
               InvalidArgument);
}

// A rate of a class the samples do not hold is undefined (NaN, null in JSON), not 0: a file
// of colliding samples only says nothing about false positives.
TEST(Metrics, RatesOfAnAbsentClassAreUndefined) {
  Eigen::VectorXf p(4);
  p << 0.1f, 0.4f, 0.6f, 0.9f;
  const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> all = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Ones(4);
  const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> none = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Zero(4);
  DetectorEvaluation a, b;
  classification_metrics(p, all, 0.5, 0.02, a);
  EXPECT_DOUBLE_EQ(a.classify, 0.5);
  EXPECT_DOUBLE_EQ(a.fn_rate, 0.5);
  EXPECT_TRUE(std::isnan(a.fp_rate));
  EXPECT_TRUE(std::isnan(a.auc));
  classification_metrics(p, none, 0.5, 0.02, b);
  EXPECT_DOUBLE_EQ(b.fp_rate, 0.5);
  EXPECT_TRUE(std::isnan(b.fn_rate));
  const DeferralOutcome oa = apply_deferral_band(p, all, 0.3, 0.7);
  EXPECT_EQ(oa.fn, 1);
  EXPECT_DOUBLE_EQ(oa.fn_rate, 0.25);
  EXPECT_TRUE(std::isnan(oa.fp_rate));
  const DeferralOutcome ob = apply_deferral_band(p, none, 0.3, 0.7);
  EXPECT_DOUBLE_EQ(ob.fp_rate, 0.25);
  EXPECT_TRUE(std::isnan(ob.fn_rate));
}

TEST(Metrics, DeferralBandIsTheSmallestThatMeetsBothTargets) {
  std::mt19937_64 rng(33);
  std::uniform_int_distribution<int> grid(0, 30);
  const double inf = std::numeric_limits<double>::infinity();
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 20 + 11 * trial;
    Eigen::VectorXf p(n);
    Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> y(n);
    const int share = 1 + trial % 4;  // colliding share 1/5 .. 4/5
    for (int i = 0; i < n; ++i) {
      y[i] = std::uint8_t(int(rng() % 5) < share);
      p[i] = float(std::min(30, grid(rng) + (y[i] ? 8 : 0))) / 30.0f;
    }
    const double accuracy = trial % 3 == 0 ? 0.97 : trial % 3 == 1 ? 0.9 : 0.99;
    const double fn_target = 0.01 * (trial % 5);
    DetectorEvaluation ev;
    classification_metrics(p, y, 0.5, fn_target, ev, accuracy);
    double P = 0;
    for (int i = 0; i < n; ++i) P += y[i];
    const double N = n - P;
    auto band = [&](double lo, double hi, double& fn, double& fp) {
      int deferred = 0;
      fn = fp = 0;
      for (int k = 0; k < n; ++k) {
        const double q = p[k];
        if (q < lo) fn += y[k];
        else if (q >= hi) fp += !y[k];
        else ++deferred;
      }
      return deferred;
    };
    std::vector<double> cand{inf};
    for (int k = 0; k < n; ++k) cand.push_back(p[k]);
    auto smallest = [&](double fn_budget, double err_budget) {
      int best = n + 1;
      for (double lo : cand)
        for (double hi : cand) {
          if (hi < lo) continue;
          double fn, fp;
          const int d = band(lo, hi, fn, fp);
          if (fn <= fn_budget && fn + fp <= err_budget) best = std::min(best, d);
        }
      return best;
    };
    const int best = smallest(std::floor(fn_target * P + 1e-9), std::floor((1 - accuracy) * n + 1e-9));
    ASSERT_LE(best, n) << trial;
    // With a confidence level the budgets are the Wilson ones (scanned here from the bound's
    // formula at z = 1.2816, the 90% normal quantile): the same search, never a smaller band.
    {
      auto wilson = [](int m, double rate) {
        const double z = 1.2815515655446004, z2 = z * z;
        int k = 0;
        for (int c = 0; c <= m; ++c) {
          const double q = double(c) / m;
          if ((q + z2 / (2 * m) + z * std::sqrt(q * (1 - q) / m + z2 / (4.0 * m * m))) / (1 + z2 / m) <= rate) k = c;
        }
        return m > 0 ? k : 0;
      };
      DetectorEvaluation evc;
      classification_metrics(p, y, 0.5, fn_target, evc, accuracy, 0.9);
      const int bestc = smallest(wilson(int(P), fn_target), wilson(n, 1 - accuracy));
      EXPECT_NEAR(evc.defer_share * n, bestc, 1e-9) << trial;
      EXPECT_GE(bestc, best) << trial;
      EXPECT_EQ(evc.defer_confidence, 0.9);
    }
    EXPECT_NEAR(ev.defer_share * n, best, 1e-9) << trial;
    double fn, fp;
    EXPECT_EQ(band(ev.defer_lo, ev.defer_hi, fn, fp), best) << trial;
    EXPECT_LE(ev.defer_lo, ev.defer_hi);
    EXPECT_NEAR(ev.defer_classify, 1 - (fn + fp) / n, 1e-12) << trial;
    EXPECT_NEAR(ev.defer_fn_rate, P > 0 ? fn / P : 0.0, 1e-12);
    EXPECT_NEAR(ev.defer_fp_rate, N > 0 ? fp / N : 0.0, 1e-12);
    EXPECT_GE(ev.defer_classify, accuracy - 1e-12);
    EXPECT_LE(ev.defer_fn_rate, fn_target + 1e-12);
    // Applying the band it names gives back its figures, and counts as the brute force does.
    const DeferralOutcome o = apply_deferral_band(p, y, ev.defer_lo, ev.defer_hi);
    EXPECT_EQ(o.deferred, best) << trial;
    EXPECT_EQ(o.fn, fn);
    EXPECT_EQ(o.fp, fp);
    EXPECT_EQ(o.colliding, P);
    EXPECT_DOUBLE_EQ(o.share, ev.defer_share);
    EXPECT_DOUBLE_EQ(o.classify, ev.defer_classify);
    EXPECT_DOUBLE_EQ(o.fp_rate, ev.defer_fp_rate);
    EXPECT_DOUBLE_EQ(o.fn_rate, ev.defer_fn_rate);
    // Any other band: the brute-force counts.
    const double lo2 = cand[size_t(trial) % cand.size()], hi2 = std::max(lo2, double(p[trial % n]));
    const DeferralOutcome o2 = apply_deferral_band(p, y, lo2, hi2);
    double fn2, fp2;
    EXPECT_EQ(o2.deferred, band(lo2, hi2, fn2, fp2)) << trial;
    EXPECT_EQ(o2.fn, fn2);
    EXPECT_EQ(o2.fp, fp2);
  }
  {
    // Bad bands and sizes are typed errors.
    Eigen::VectorXf q(2);
    q << 0.2f, 0.8f;
    Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> yy(2), y1(1);
    yy << 0, 1;
    y1 << 0;
    EXPECT_THROW(apply_deferral_band(q, yy, 0.6, 0.4), InvalidArgument);
    EXPECT_THROW(apply_deferral_band(q, yy, -0.1, 0.4), InvalidArgument);
    EXPECT_THROW(apply_deferral_band(q, yy, std::nan(""), 0.4), InvalidArgument);
    EXPECT_THROW(apply_deferral_band(q, y1, 0.1, 0.4), InvalidArgument);
    // [0, inf) defers everything; [inf, inf) answers all free; [0, 0) all colliding.
    EXPECT_EQ(apply_deferral_band(q, yy, 0, inf).deferred, 2);
    EXPECT_EQ(apply_deferral_band(q, yy, inf, inf).fn, 1);
    EXPECT_EQ(apply_deferral_band(q, yy, 0, 0).fp, 1);
    EXPECT_DOUBLE_EQ(apply_deferral_band(q, yy, 0, 0).fp_rate, 1.0);
  }
  // A perfect ranking defers nothing; accuracy 1 with a useless ranking defers the mixed
  // middle; the target must lie in [0, 1].
  Eigen::VectorXf p(6);
  p << 0.1f, 0.2f, 0.3f, 0.7f, 0.8f, 0.9f;
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> y(6);
  y << 0, 0, 0, 1, 1, 1;
  DetectorEvaluation ev;
  classification_metrics(p, y, 0.5, 0.0, ev, 1.0);
  EXPECT_EQ(ev.defer_share, 0.0);
  EXPECT_EQ(ev.defer_classify, 1.0);
  EXPECT_EQ(ev.defer_lo, ev.defer_hi);
  y << 0, 1, 0, 1, 0, 1;
  classification_metrics(p, y, 0.5, 0.0, ev, 1.0);
  EXPECT_NEAR(ev.defer_share, 4.0 / 6.0, 1e-12);  // [0.2, 0.9): the ends are answered, no error
  EXPECT_EQ(ev.defer_lo, double(0.2f));
  EXPECT_EQ(ev.defer_hi, double(0.9f));
  EXPECT_THROW(classification_metrics(p, y, 0.5, 0.0, ev, 1.5), InvalidArgument);
  // No samples: nothing deferred, the band is empty at infinity.
  classification_metrics(Eigen::VectorXf(0), Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>(0), 0.5,
                         0.02, ev);
  EXPECT_EQ(ev.defer_share, 0.0);
  EXPECT_TRUE(std::isinf(ev.defer_lo));
}

TEST(Metrics, ThresholdAucAndFnTargetMatchBruteForce) {
  std::mt19937_64 rng(21);
  std::uniform_int_distribution<int> grid(0, 20);
  for (int trial = 0; trial < 20; ++trial) {
    const int n = 50 + 37 * trial;
    Eigen::VectorXf p(n);
    Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> y(n);
    for (int i = 0; i < n; ++i) {
      y[i] = std::uint8_t(rng() % 3 != 0);
      p[i] = float(std::min(20, grid(rng) + (y[i] ? 4 : 0))) / 20.0f;  // informative, tied
    }
    const double threshold = 0.05 * (trial % 20), target = 0.01 * (trial % 7);
    DetectorEvaluation ev;
    classification_metrics(p, y, threshold, target, ev);
    double P = 0, N = 0, tp = 0, fp = 0, wins = 0;
    for (int i = 0; i < n; ++i) {
      (y[i] ? P : N) += 1;
      if (p[i] >= threshold) (y[i] ? tp : fp) += 1;
    }
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        if (y[i] && !y[j]) wins += p[i] > p[j] ? 1.0 : p[i] == p[j] ? 0.5 : 0.0;
    EXPECT_NEAR(ev.auc, wins / (P * N), 1e-12) << trial;
    EXPECT_EQ(ev.confusion[1][1], std::int64_t(tp));
    EXPECT_EQ(ev.confusion[0][1], std::int64_t(fp));
    EXPECT_NEAR(ev.fn_rate, (P - tp) / P, 1e-12);
    EXPECT_NEAR(ev.classify, (tp + N - fp) / n, 1e-12);
    // The largest threshold among the data's values (and 1) whose fn rate is within the target.
    double best = -1;
    for (int i = -1; i < n; ++i) {
      const double t = i < 0 ? 1.0 : double(p[i]);
      double miss = 0;
      for (int k = 0; k < n; ++k) miss += y[k] && double(p[k]) < t;
      if (miss <= std::floor(target * P + 1e-9)) best = std::max(best, t);
    }
    EXPECT_EQ(ev.fn_target_threshold, best) << trial;
    double fpt = 0, tpt = 0;
    for (int k = 0; k < n; ++k)
      if (double(p[k]) >= best) (y[k] ? tpt : fpt) += 1;
    EXPECT_NEAR(ev.fn_target_fp_rate, fpt / N, 1e-12);
    EXPECT_NEAR(ev.fn_target_classify, (tpt + N - fpt) / n, 1e-12);
    EXPECT_LE((P - tpt) / P, target + 1e-12);
  }
  // One class only: the threshold-free figures are undefined, the rest is still counted.
  DetectorEvaluation one;
  classification_metrics(Eigen::VectorXf::Constant(5, 0.7f),
                         Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Ones(5), 0.5, 0.02, one);
  EXPECT_TRUE(std::isnan(one.auc));
  EXPECT_EQ(one.classify, 1.0);
  EXPECT_THROW(classification_metrics(Eigen::VectorXf::Zero(3),
                                      Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Zero(2), 0.5,
                                      0.02, one),
               InvalidArgument);
  EXPECT_THROW(classification_metrics(Eigen::VectorXf::Zero(2),
                                      Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>::Zero(2), 1.5,
                                      0.02, one),
               InvalidArgument);
}

// The networks' threads are libtorch's OpenMP threads only: OpenBLAS's own pool stays at one
// thread whatever the count (two pools on the same cores starve each other; see
// set_torch_threads in src/nn/torch_util.h), also after training with several threads.
TEST(Detector, ThreadCountsLeaveOpenBlasSingleThreaded) {
  using Get = int (*)();
  const auto get = reinterpret_cast<Get>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  if (!get) GTEST_SKIP() << "the BLAS in use is not OpenBLAS";
  set_detector_threads(2);
  EXPECT_EQ(get(), 1);
  DetectorNetOptions o = small_options();
  o.epochs = 1;
  o.threads = 2;
  CollisionDetectorNet::train(synthetic(64, 3), 2, o);
  EXPECT_EQ(get(), 1);
  set_detector_threads(1);
  EXPECT_EQ(get(), 1);
}
