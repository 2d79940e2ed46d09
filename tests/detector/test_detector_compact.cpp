// Warm starts, compact layer widths and distillation of the stage-2 detector (issue 7), on
// synthetic labelled sets built in memory.
#include <gtest/gtest.h>

#include "../common/synthetic_samples.h"
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <random>

#include "mesh/errors.h"
#include "nn/detector.h"

using namespace lcol;
namespace fs = std::filesystem;

namespace {

// K domains, D = 2: domain k collides when a fixed linear form of (Z0[k], Z_k) exceeds 0.6.
LabelledSamples synthetic(int M, std::uint64_t seed, int K = 2) {
  return test::synthetic_samples(M, seed, K, [](int k) {
    return std::array<double, 3>{k % 2 ? -0.6 : 1.0, 0.8, -0.5};
  });
}

DetectorNetOptions tiny() {
  DetectorNetOptions o;
  o.cse_hidden = {32, 16};
  o.cp_hidden = {16, 8};
  o.classifier_hidden = {8};
  o.epochs = 2;
  return o;
}

struct TempDir {
  fs::path p;
  TempDir() {
    p = fs::temp_directory_path() / ("lcol_compact_" + std::to_string(getpid()) + "_" + std::to_string(std::rand()));
    fs::create_directories(p);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(p, ec);
  }
  std::string file(const std::string& n) const { return (p / n).string(); }
};

bool same(const DetectorPrediction& a, const DetectorPrediction& b) {
  return a.probability == b.probability && a.energy == b.energy && a.domain_energy == b.domain_energy;
}

struct Stop {};

}  // namespace

TEST(WarmStart, StartsFromTheInitAndIsReproducible) {
  const LabelledSamples a = synthetic(300, 1), b = synthetic(400, 2);
  TempDir d;
  const CollisionDetectorNet first = CollisionDetectorNet::train(a, 2, tiny());
  first.save(d.file("first.pt"));
  // No epochs: exactly the init's function (weights and normalisation kept), on new data.
  DetectorNetOptions o = tiny();
  o.init = d.file("first.pt");
  o.epochs = 0;
  const CollisionDetectorNet zero = CollisionDetectorNet::train(b, 2, o);
  EXPECT_TRUE(same(zero.predict(b.zall), first.predict(b.zall)));
  EXPECT_EQ(zero.energy_scale(), first.energy_scale());
  EXPECT_EQ(zero.trained_samples(), 400);
  // Training on from there: the same result twice, another one than from fresh weights.
  o.epochs = 2;
  const CollisionDetectorNet w1 = CollisionDetectorNet::train(b, 2, o);
  const CollisionDetectorNet w2 = CollisionDetectorNet::train(b, 2, o);
  EXPECT_TRUE(same(w1.predict(b.zall), w2.predict(b.zall)));
  const CollisionDetectorNet fresh = CollisionDetectorNet::train(b, 2, tiny());
  EXPECT_FALSE(same(w1.predict(b.zall), fresh.predict(b.zall)));
  // Interrupted and resumed from its checkpoint: the same weights.
  const std::string ck = d.file("ck.pt");
  EXPECT_THROW(CollisionDetectorNet::train(b, 2, o, ck,
                                           [](const DetectorProgress& p) {
                                             if (p.epoch == 1) throw Stop{};
                                           }),
               Stop);
  const CollisionDetectorNet res = CollisionDetectorNet::train(b, 2, o, ck);
  EXPECT_TRUE(same(res.predict(b.zall), w1.predict(b.zall)));
  // That checkpoint does not resume a run from another init.
  w1.save(d.file("other.pt"));
  DetectorNetOptions o2 = o;
  o2.init = d.file("other.pt");
  EXPECT_THROW(CollisionDetectorNet::train(b, 2, o2, ck), Error);
}

TEST(WarmStart, OtherArchitectureOrCodesAreTypedErrors) {
  const LabelledSamples a = synthetic(100, 3);
  TempDir d;
  CollisionDetectorNet::train(a, 2, tiny()).save(d.file("init.pt"));
  DetectorNetOptions o = tiny();
  o.init = d.file("init.pt");
  o.cp_hidden = {16};
  EXPECT_THROW(CollisionDetectorNet::train(a, 2, o), InvalidArgument);
  o = tiny();
  o.init = d.file("init.pt");
  o.activation = Activation::SiLU;
  EXPECT_THROW(CollisionDetectorNet::train(a, 2, o), InvalidArgument);
  o = tiny();
  o.init = d.file("init.pt");
  o.variant = DetectorVariant::Entropy;
  EXPECT_THROW(CollisionDetectorNet::train(a, 2, o), InvalidArgument);
  o = tiny();
  o.init = d.file("init.pt");
  EXPECT_THROW(CollisionDetectorNet::train(synthetic(100, 3, 3), 3, o), TopologyError);
  o.init = d.file("missing.pt");
  EXPECT_THROW(CollisionDetectorNet::train(a, 2, o), IoError);
}

TEST(Compact, PresetsWidthsRoundTripAndFewerFlops) {
  DetectorNetOptions full, compact;
  apply_detector_size("full", full);
  apply_detector_size("compact", compact);
  EXPECT_EQ(full.cse_hidden, (std::vector<int>{512, 256, 256}));
  EXPECT_EQ(full.cp_hidden, (std::vector<int>{512, 256, 256, 128}));
  EXPECT_EQ(compact.cse_hidden, (std::vector<int>{256, 128}));
  EXPECT_EQ(compact.cp_hidden, (std::vector<int>{128, 64}));
  EXPECT_EQ(compact.classifier_hidden, (std::vector<int>{32}));
  EXPECT_THROW(apply_detector_size("huge", full), InvalidArgument);
  EXPECT_EQ(parse_widths("256,128"), (std::vector<int>{256, 128}));
  EXPECT_EQ(parse_widths("", true), std::vector<int>{});
  for (const char* bad : {"", "256,", ",1", "a", "0", "12x", "-3", "1,,2"})
    EXPECT_THROW(parse_widths(bad), InvalidArgument) << bad;
  // SCAPE's code size (|Z0| = 10, |Zk| = 4 -> L = 50), no training needed for the count.
  const LabelledSamples s = synthetic(40, 4, 10);
  ASSERT_EQ(s.zall.cols(), 30);  // D = 2 here
  full.epochs = compact.epochs = 0;
  const CollisionDetectorNet nf = CollisionDetectorNet::train(s, 10, full);
  const CollisionDetectorNet nc = CollisionDetectorNet::train(s, 10, compact);
  std::printf("FLOPs per sample (L = 30, K = 10): full %lld, compact %lld (%.1fx)\n",
              (long long)nf.flops_per_sample(), (long long)nc.flops_per_sample(),
              double(nf.flops_per_sample()) / double(nc.flops_per_sample()));
  EXPECT_LT(5 * nc.flops_per_sample(), nf.flops_per_sample());
  // A compact detector, trained, saved and loaded: the widths and the predictions.
  TempDir d;
  const LabelledSamples t = synthetic(300, 5);
  DetectorNetOptions o = tiny();
  o.cse_hidden = {24};
  o.cp_hidden = {};
  o.classifier_hidden = {};
  const CollisionDetectorNet net = CollisionDetectorNet::train(t, 2, o);
  net.save(d.file("c.pt"));
  const CollisionDetectorNet back = CollisionDetectorNet::load(d.file("c.pt"), 6, 2);
  EXPECT_EQ(back.options().cse_hidden, o.cse_hidden);
  EXPECT_EQ(back.options().cp_hidden, o.cp_hidden);
  EXPECT_EQ(back.options().classifier_hidden, o.classifier_hidden);
  EXPECT_EQ(back.flops_per_sample(), net.flops_per_sample());
  EXPECT_TRUE(same(back.predict(t.zall), net.predict(t.zall)));
  const DetectorEvaluation e1 = evaluate(net, t), e2 = evaluate(back, t);
  EXPECT_EQ(e1.confusion, e2.confusion);
}

TEST(Distill, SoftTargetsFromATeacher) {
  const LabelledSamples s = synthetic(300, 6);
  TempDir d;
  DetectorNetOptions big = tiny();
  big.cse_hidden = {64, 32};
  big.epochs = 4;
  CollisionDetectorNet::train(s, 2, big).save(d.file("teacher.pt"));
  DetectorNetOptions o = tiny();
  o.teacher = d.file("teacher.pt");
  // distill = 0: the hard labels exactly (same weights as without a teacher).
  o.distill = 0;
  EXPECT_TRUE(same(CollisionDetectorNet::train(s, 2, o).predict(s.zall),
                   CollisionDetectorNet::train(s, 2, tiny()).predict(s.zall)));
  o.distill = 1;
  std::vector<double> acc;
  const CollisionDetectorNet st =
      CollisionDetectorNet::train(s, 2, o, "", [&](const DetectorProgress& p) { acc.push_back(p.val_accuracy); });
  EXPECT_FALSE(same(st.predict(s.zall), CollisionDetectorNet::train(s, 2, tiny()).predict(s.zall)));
  ASSERT_EQ(acc.size(), 2u);
  EXPECT_GT(acc.back(), 0.3);  // against the exact labels, a proper share
  o.distill = 1.5;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, o), InvalidArgument);
}

// Transfer codes: unlabelled codes fitted to the teacher's outputs. A student that sees only
// 40 labels but 4000 transfer codes agrees with its teacher on independent codes far more
// often than one distilled on the 40 labelled codes alone; the codes make training
// reproducible and exactly resumable, and bad transfer sets are typed errors.
TEST(Distill, TransferCodesCarryTheTeacherBeyondTheLabels) {
  const LabelledSamples big = synthetic(3000, 21), few = synthetic(40, 22), fresh = synthetic(3000, 23);
  TempDir d;
  DetectorNetOptions to = tiny();
  to.cse_hidden = {64, 32};
  to.epochs = 12;
  to.lr_final = 0.05;
  const CollisionDetectorNet teacher = CollisionDetectorNet::train(big, 2, to);
  teacher.save(d.file("teacher.pt"));
  const Eigen::VectorXf pt = teacher.probabilities(fresh.zall);
  auto agreement = [&](const CollisionDetectorNet& n) {
    const Eigen::VectorXf p = n.probabilities(fresh.zall);
    int same_side = 0;
    for (int i = 0; i < p.size(); ++i) same_side += (p[i] >= 0.5f) == (pt[i] >= 0.5f);
    return double(same_side) / double(p.size());
  };
  DetectorNetOptions o = tiny();
  o.teacher = d.file("teacher.pt");
  o.distill = 1;
  o.epochs = 40;
  o.batch = 8;
  o.lr = 5e-3;
  o.train_fraction = 1;
  const double without = agreement(CollisionDetectorNet::train(few, 2, o));
  // Transfer codes from the same distribution as the samples (uniform in [-1, 1]^L).
  o.transfer = std::make_shared<const MatrixXfR>(synthetic(4000, 24).zall);
  const CollisionDetectorNet with = CollisionDetectorNet::train(few, 2, o);
  const double with_transfer = agreement(with);
  EXPECT_GT(with_transfer, 0.95);  // here 92.8% -> 96.7%: the disagreement halves
  EXPECT_GT(with_transfer, without + 0.02) << "without " << without << ", with " << with_transfer;
  // Not stored with the detector.
  EXPECT_FALSE(with.options().transfer);

  // Reproducible, and an interrupted run resumes to the same weights.
  EXPECT_TRUE(same(CollisionDetectorNet::train(few, 2, o).predict(fresh.zall), with.predict(fresh.zall)));
  const std::string ck = d.file("transfer.ckpt");
  EXPECT_THROW(CollisionDetectorNet::train(few, 2, o, ck,
                                           [](const DetectorProgress& p) {
                                             if (p.epoch == 3) throw Stop{};
                                           }),
               Stop);
  EXPECT_TRUE(same(CollisionDetectorNet::train(few, 2, o, ck).predict(fresh.zall), with.predict(fresh.zall)));
  // The checkpoint belongs to these transfer codes: others are refused.
  fs::remove(ck);
  EXPECT_THROW(CollisionDetectorNet::train(few, 2, o, ck,
                                           [](const DetectorProgress& p) {
                                             if (p.epoch == 1) throw Stop{};
                                           }),
               Stop);
  DetectorNetOptions other = o;
  other.transfer = std::make_shared<const MatrixXfR>(synthetic(4000, 25).zall);
  EXPECT_THROW(CollisionDetectorNet::train(few, 2, other, ck), Error);

  // Typed errors: no teacher, wrong width, non-finite codes.
  DetectorNetOptions bad = o;
  bad.teacher.clear();
  EXPECT_THROW(CollisionDetectorNet::train(few, 2, bad), InvalidArgument);
  bad = o;
  bad.transfer = std::make_shared<const MatrixXfR>(MatrixXfR::Zero(10, 5));
  EXPECT_THROW(CollisionDetectorNet::train(few, 2, bad), InvalidArgument);
  MatrixXfR nan = synthetic(10, 26).zall;
  nan(3, 2) = std::numeric_limits<float>::quiet_NaN();
  bad.transfer = std::make_shared<const MatrixXfR>(nan);
  EXPECT_THROW(CollisionDetectorNet::train(few, 2, bad), InvalidArgument);
}

// The clearance head: on synthetic samples whose clearance is the distance of the code to
// the nearest domain's collision plane (0 when colliding), the head learns it (held-out
// correlation), the classifier reads it, and the head round-trips through a file; samples
// without clearance, a warm start across the head, and a negative weight are typed errors.
TEST(ClearanceHead, RegressesTheClearanceRoundTripsAndResumes) {
  auto with_clearance = [](LabelledSamples s) {
    const int K = 2, D = 2;
    s.clearance.resize(s.size());
    for (std::int64_t i = 0; i < s.size(); ++i) {
      double c = 1e9;
      for (int k = 0; k < K; ++k) {
        const double w0 = k % 2 ? -0.6 : 1.0, w1 = 0.8, w2 = -0.5;
        const double a = w0 * s.zall(i, k) + w1 * s.zall(i, K + D * k) + w2 * s.zall(i, K + D * k + 1) - 0.6;
        c = std::min(c, std::max(0.0, -a) / std::sqrt(w0 * w0 + w1 * w1 + w2 * w2));
      }
      s.clearance[i] = float(0.01 * c);  // mesh units
    }
    return s;
  };
  const LabelledSamples s = with_clearance(synthetic(1500, 31)), t = with_clearance(synthetic(800, 32));
  DetectorNetOptions o = tiny();
  o.epochs = 8;
  o.lr = 3e-3;
  o.w_clear = 1;
  const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, o);
  EXPECT_TRUE(net.has_clearance_head());
  const DetectorPrediction p = net.predict(t.zall);
  ASSERT_EQ(p.clearance.size(), t.size());
  const Eigen::ArrayXd a = p.clearance.array(), b = t.clearance.cast<double>().array();
  const double corr = ((a - a.mean()) * (b - b.mean())).mean() /
                      std::sqrt((a - a.mean()).square().mean() * (b - b.mean()).square().mean());
  EXPECT_GT(corr, 0.9);
  // More FLOPs than without the head, by its S0 x 1 map and one classifier input.
  DetectorNetOptions plain = o;
  plain.w_clear = 0;
  const CollisionDetectorNet without = CollisionDetectorNet::train(s, 2, plain);
  EXPECT_FALSE(without.has_clearance_head());
  EXPECT_EQ(without.predict(t.zall).clearance.size(), 0);
  EXPECT_EQ(net.flops_per_sample() - without.flops_per_sample(), 2 * (16 + 8));
  TempDir d;
  net.save(d.file("c.pt"));
  const CollisionDetectorNet back = CollisionDetectorNet::load(d.file("c.pt"));
  EXPECT_TRUE(back.has_clearance_head());
  EXPECT_EQ(back.options().w_clear, 1.0);
  const DetectorPrediction q = back.predict(t.zall);
  EXPECT_TRUE(same(q, p));
  EXPECT_EQ(q.clearance, p.clearance);
  // Interrupted and resumed: the same weights; a warm start keeps the head and its unit.
  const std::string ck = d.file("c.ckpt");
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, o, ck,
                                           [](const DetectorProgress& pr) {
                                             if (pr.epoch == 3) throw Stop{};
                                           }),
               Stop);
  EXPECT_EQ(CollisionDetectorNet::train(s, 2, o, ck).predict(t.zall).clearance, p.clearance);
  DetectorNetOptions warm = o;
  warm.init = d.file("c.pt");
  warm.epochs = 0;
  EXPECT_EQ(CollisionDetectorNet::train(s, 2, warm).predict(t.zall).clearance, p.clearance);
  // Errors.
  warm.w_clear = 0;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, warm), InvalidArgument);  // other architecture
  EXPECT_THROW(CollisionDetectorNet::train(synthetic(100, 33), 2, o), InvalidArgument);  // no clearance
  DetectorNetOptions neg = o;
  neg.w_clear = -1;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, neg), InvalidArgument);
  LabelledSamples nan = s;
  nan.clearance[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(CollisionDetectorNet::train(nan, 2, o), InvalidArgument);
}

// The contact head: with R = 2 regions (T = 3 types: (0,0), (0,1), (1,1)) and the synthetic
// rule "type (k,k) when domain k collides", the head learns each type (held-out accuracy), its
// noisy OR is the collision probability (1 - prod (1 - q_t), also through the logit and its
// gradient), it replaces the classifier (FLOPs), and it round-trips through a file and a
// checkpoint; samples without contact rows, a warm start across the head and a negative
// weight are typed errors.
TEST(ContactHead, LearnsTheTypesTheirNoisyOrIsTheProbabilityAndRoundTrips) {
  auto with_contacts = [](LabelledSamples s) {
    s.contact_regions = 2;
    s.contacts.setZero(s.size(), 1);
    for (std::int64_t i = 0; i < s.size(); ++i)
      s.contacts(i, 0) = std::uint8_t((s.domain_energy(i, 0) > 0 ? 1 : 0) | (s.domain_energy(i, 1) > 0 ? 4 : 0));
    return s;
  };
  const LabelledSamples s = with_contacts(synthetic(1500, 41)), t = with_contacts(synthetic(800, 42));
  DetectorNetOptions o = tiny();
  o.epochs = 8;
  o.lr = 3e-3;
  o.w_contact = 2;
  const CollisionDetectorNet net = CollisionDetectorNet::train(s, 2, o);
  EXPECT_EQ(net.contact_regions(), 2);
  const DetectorPrediction p = net.predict(t.zall);
  ASSERT_EQ(p.contact_probability.rows(), t.size());
  ASSERT_EQ(p.contact_probability.cols(), 3);
  int right_types = 0, right = 0;
  for (std::int64_t i = 0; i < t.size(); ++i) {
    double free = 1;
    for (int k = 0; k < 3; ++k) free *= 1 - double(p.contact_probability(i, k));
    const double want = 1 - free;  // P(free) is capped at exp(-1e-6): p >= 1e-6
    EXPECT_NEAR(p.probability[i], want, 2e-5 + 1e-4 * want) << i;
    right_types += (p.contact_probability(i, 0) >= 0.5) == (t.contacts(i, 0) & 1 ? true : false);
    right_types += (p.contact_probability(i, 2) >= 0.5) == (t.contacts(i, 0) & 4 ? true : false);
    right += (p.probability[i] >= 0.5) == (t.colliding[i] != 0);
  }
  EXPECT_GT(double(right_types) / double(2 * t.size()), 0.9);
  EXPECT_GT(double(right) / double(t.size()), 0.9);
  EXPECT_LT(p.contact_probability.col(1).maxCoeff(), 0.5);  // (0,1) never occurs
  // evaluate() reports the head's types against the samples' own (counted here directly).
  const DetectorEvaluation ev = evaluate(net, t);
  ASSERT_TRUE(ev.contact_types.has_value());
  const ContactTypeStats& ct = *ev.contact_types;
  EXPECT_EQ(ct.regions, 2);
  EXPECT_EQ(ct.samples, t.size());
  for (int k = 0; k < 3; ++k) {
    std::int64_t pos = 0, pred = 0, hit = 0;
    for (std::int64_t i = 0; i < t.size(); ++i) {
      const bool y = (t.contacts(i, 0) >> k) & 1, q = p.contact_probability(i, k) >= 0.5f;
      pos += y, pred += q, hit += y && q;
    }
    EXPECT_EQ(ct.positives[size_t(k)], pos) << k;
    EXPECT_EQ(ct.predicted[size_t(k)], pred) << k;
    EXPECT_EQ(ct.hits[size_t(k)], hit) << k;
  }
  EXPECT_EQ(ct.positives[1], 0);
  EXPECT_EQ(ct.types_present, 2);
  EXPECT_GT(ct.recall, 0.8);
  EXPECT_GT(ct.exact_sets, 0.8);
  EXPECT_FALSE(evaluate(net, synthetic(50, 44)).contact_types.has_value());  // samples without types
  // The logit is the noisy OR's, and its gradient matches central differences.
  float z[6], g[6];
  for (int j = 0; j < 6; ++j) z[j] = t.zall(3, j);
  const double l = net.logit_and_gradient(z, g);
  EXPECT_NEAR(1 / (1 + std::exp(-l)), p.probability[3], 1e-5);
  for (int j = 0; j < 6; ++j) {
    float a[6], b[6], ga[6];
    std::copy(z, z + 6, a), std::copy(z, z + 6, b);
    a[j] += 1e-2f, b[j] -= 1e-2f;
    const double fd = (net.logit_and_gradient(a, ga) - net.logit_and_gradient(b, ga)) / 2e-2;
    EXPECT_NEAR(g[j], fd, 0.05 * std::abs(fd) + 0.02) << j;
  }
  // FLOPs: no classifier MLP (8 + 8 x 1 multiply-adds on K = 2 inputs), the S0 x T map instead.
  DetectorNetOptions plain = o;
  plain.w_contact = 0;
  const CollisionDetectorNet without = CollisionDetectorNet::train(s, 2, plain);
  EXPECT_EQ(without.contact_regions(), 0);
  EXPECT_EQ(without.predict(t.zall).contact_probability.size(), 0);
  EXPECT_EQ(net.flops_per_sample() - without.flops_per_sample(), 2 * (16 * 3) - 2 * (2 * 8 + 8 * 1));
  // File and checkpoint round trips, a 0-epoch warm start.
  TempDir d;
  net.save(d.file("c.pt"));
  const CollisionDetectorNet back = CollisionDetectorNet::load(d.file("c.pt"));
  EXPECT_EQ(back.contact_regions(), 2);
  EXPECT_EQ(back.options().w_contact, 2.0);
  const DetectorPrediction q = back.predict(t.zall);
  EXPECT_TRUE(same(q, p));
  EXPECT_EQ(q.contact_probability, p.contact_probability);
  const std::string ck = d.file("c.ckpt");
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, o, ck,
                                           [](const DetectorProgress& pr) {
                                             if (pr.epoch == 3) throw Stop{};
                                           }),
               Stop);
  EXPECT_EQ(CollisionDetectorNet::train(s, 2, o, ck).predict(t.zall).probability, p.probability);
  DetectorNetOptions warm = o;
  warm.init = d.file("c.pt");
  warm.epochs = 0;
  EXPECT_EQ(CollisionDetectorNet::train(s, 2, warm).predict(t.zall).probability, p.probability);
  // With depth targets too (the header then holds both).
  DetectorNetOptions depth = o;
  depth.pd_target = PdTarget::Depth;
  depth.epochs = 1;
  const CollisionDetectorNet dn = CollisionDetectorNet::train(s, 2, depth);
  dn.save(d.file("cd.pt"));
  const CollisionDetectorNet dback = CollisionDetectorNet::load(d.file("cd.pt"));
  EXPECT_EQ(dback.pd_target(), PdTarget::Depth);
  EXPECT_EQ(dback.contact_regions(), 2);
  EXPECT_EQ(dback.predict(t.zall).probability, dn.predict(t.zall).probability);
  // Errors.
  warm.w_contact = 0;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, warm), InvalidArgument);  // other architecture
  EXPECT_THROW(CollisionDetectorNet::train(synthetic(100, 43), 2, o), InvalidArgument);  // no contacts
  LabelledSamples wrong = s;
  wrong.contact_regions = 5;  // rows of 2 bytes expected
  EXPECT_THROW(CollisionDetectorNet::train(wrong, 2, o), InvalidArgument);
  DetectorNetOptions neg = o;
  neg.w_contact = -1;
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, neg), InvalidArgument);
}

// An ensemble is the mean logit of its members (so its probability is the sigmoid of that),
// its energies the mean energies, its gradient the mean gradient; it round-trips through one
// file, nests flat, counts every member's FLOPs, and refuses members of other codes, a
// variant mix, or a warm start from it.
TEST(Ensemble, MeanOfMembersRoundTripsAndRefusesMismatches) {
  const LabelledSamples s = synthetic(300, 31);
  TempDir d;
  std::vector<CollisionDetectorNet> nets;
  std::vector<std::string> files;
  for (int i = 0; i < 3; ++i) {
    DetectorNetOptions o = tiny();
    o.seed = std::uint64_t(10 + i);
    o.activation = Activation::SiLU;
    if (i == 2) o.cse_hidden = {24, 12};  // architectures may differ
    nets.push_back(CollisionDetectorNet::train(s, 2, o));
    files.push_back(d.file("m" + std::to_string(i) + ".pt"));
    nets.back().save(files.back());
  }
  const int L = 6, M = int(s.size());
  // Per member: logits (from the probabilities), energies and gradients at a few codes.
  Eigen::MatrixXd logit(M, 3), energy(M, 3), dom0(M, 3);
  for (int i = 0; i < 3; ++i) {
    const DetectorPrediction p = nets[size_t(i)].predict(s.zall);
    for (int r = 0; r < M; ++r) {
      float g[6];
      logit(r, i) = nets[size_t(i)].logit_and_gradient(s.zall.row(r).data(), g);
      energy(r, i) = p.energy[r];
      dom0(r, i) = p.domain_energy(r, 0);
    }
  }
  std::vector<CollisionDetectorNet> two;
  two.push_back(CollisionDetectorNet::load(files[0]));
  two.push_back(CollisionDetectorNet::load(files[1]));
  std::vector<CollisionDetectorNet> outer;
  outer.push_back(CollisionDetectorNet::ensemble(std::move(two)));  // nested: flattened
  outer.push_back(CollisionDetectorNet::load(files[2]));
  const CollisionDetectorNet e = CollisionDetectorNet::ensemble(std::move(outer));
  EXPECT_EQ(e.ensemble_size(), 3);
  EXPECT_EQ(e.flops_per_sample(),
            nets[0].flops_per_sample() + nets[1].flops_per_sample() + nets[2].flops_per_sample());
  const DetectorPrediction pe = e.predict(s.zall);
  for (int r = 0; r < M; ++r) {
    const double mean_logit = logit.row(r).mean();
    float g[6];
    EXPECT_NEAR(e.logit_and_gradient(s.zall.row(r).data(), g), mean_logit, 1e-5 * (1 + std::abs(mean_logit)));
    EXPECT_NEAR(pe.probability[r], 1 / (1 + std::exp(-mean_logit)), 1e-5);
    EXPECT_NEAR(pe.energy[r], energy.row(r).mean(), 1e-5 * (1e-12 + energy.row(r).cwiseAbs().maxCoeff()));
    EXPECT_NEAR(pe.domain_energy(r, 0), dom0.row(r).mean(), 1e-5 * (1e-12 + dom0.row(r).cwiseAbs().maxCoeff()));
  }
  // Gradient: the mean of the members' gradients.
  {
    Eigen::VectorXf z = s.zall.row(3).transpose(), ge(L), sum = Eigen::VectorXf::Zero(L), gi(L);
    e.logit_and_gradient(z.data(), ge.data());
    for (const auto& n : nets) {
      n.logit_and_gradient(z.data(), gi.data());
      sum += gi;
    }
    EXPECT_LT((ge - sum / 3).norm(), 1e-5 * (1 + ge.norm()));
  }
  e.save(d.file("ens.pt"));
  const CollisionDetectorNet back = CollisionDetectorNet::load(d.file("ens.pt"), L, 2);
  EXPECT_EQ(back.ensemble_size(), 3);
  EXPECT_TRUE(same(back.predict(s.zall), pe));
  const DetectorEvaluation ev = evaluate(back, s);
  EXPECT_EQ(ev.samples, M);
  int right = 0;
  for (int r = 0; r < M; ++r) right += (pe.probability[r] >= 0.5f) == (s.colliding[r] != 0);
  EXPECT_DOUBLE_EQ(ev.classify, double(right) / M);
  // A warm start needs one network; a teacher may be an ensemble.
  DetectorNetOptions w = tiny();
  w.init = d.file("ens.pt");
  EXPECT_THROW(CollisionDetectorNet::train(s, 2, w), InvalidArgument);
  DetectorNetOptions t = tiny();
  t.teacher = d.file("ens.pt");
  EXPECT_NO_THROW(CollisionDetectorNet::train(s, 2, t));
  // Mismatches.
  {
    std::vector<CollisionDetectorNet> one;
    one.push_back(CollisionDetectorNet::load(files[0]));
    EXPECT_THROW(CollisionDetectorNet::ensemble(std::move(one)), InvalidArgument);
  }
  {
    const LabelledSamples wide = synthetic(200, 32, 3);  // K = 3: other codes
    std::vector<CollisionDetectorNet> mix;
    mix.push_back(CollisionDetectorNet::load(files[0]));
    mix.push_back(CollisionDetectorNet::train(wide, 3, tiny()));
    EXPECT_THROW(CollisionDetectorNet::ensemble(std::move(mix)), TopologyError);
  }
  {
    DetectorNetOptions nd = tiny();
    nd.variant = DetectorVariant::ND;
    std::vector<CollisionDetectorNet> mix;
    mix.push_back(CollisionDetectorNet::load(files[0]));
    mix.push_back(CollisionDetectorNet::train(s, 2, nd));
    EXPECT_THROW(CollisionDetectorNet::ensemble(std::move(mix)), InvalidArgument);
  }
  {
    std::vector<CollisionDetectorNet> mix;
    mix.push_back(CollisionDetectorNet::load(files[0]));
    mix.push_back(CollisionDetectorNet::load(files[1]));
    mix[1].set_model_fingerprint("0123456789abcdef");
    EXPECT_THROW(CollisionDetectorNet::ensemble(std::move(mix)), InvalidArgument);
  }
}

// Pretraining on unlabelled codes: the trunk is first fitted to targets of which the labels
// are a threshold (here the synthetic domains' linear forms a_k, as region distances are of
// the collision bit). A detector with 60 labels and 4000 pretraining codes beats one with the
// labels alone on fresh codes; pretraining reports its epochs, is reproducible and resumes
// exactly (from a labelled epoch's checkpoint, or redone when interrupted), a checkpoint
// belongs to its pretraining set, and bad sets are typed errors.
TEST(Pretrain, UnlabelledTargetsTeachTheTrunkAndResumeExactly) {
  const int K = 2;
  const LabelledSamples few = synthetic(60, 31), fresh = synthetic(3000, 33);
  auto forms = [&](const MatrixXfR& Z) {  // a_k of synthetic_samples (b = -0.6)
    MatrixXfR A(Z.rows(), K);
    for (Eigen::Index i = 0; i < Z.rows(); ++i)
      for (int k = 0; k < K; ++k)
        A(i, k) = float((k % 2 ? -0.6 : 1.0) * Z(i, k) + 0.8 * Z(i, K + 2 * k) - 0.5 * Z(i, K + 2 * k + 1) - 0.6);
    return A;
  };
  const MatrixXfR codes = synthetic(4000, 32).zall;
  auto accuracy = [&](const CollisionDetectorNet& n) {
    const Eigen::VectorXf p = n.probabilities(fresh.zall);
    int right = 0;
    for (int i = 0; i < p.size(); ++i) right += (p[i] >= 0.5f) == (fresh.colliding[i] != 0);
    return double(right) / double(p.size());
  };
  DetectorNetOptions o = tiny();
  o.activation = Activation::SiLU;
  o.epochs = 30;
  o.batch = 8;
  o.lr = 3e-3;
  o.lr_final = 0.05;
  o.train_fraction = 1;
  const double without = accuracy(CollisionDetectorNet::train(few, K, o));
  o.pretrain_codes = std::make_shared<const MatrixXfR>(codes);
  o.pretrain_targets = std::make_shared<const MatrixXfR>(forms(codes));
  o.pretrain_epochs = 4;
  o.pretrain_batch = 32;
  std::vector<DetectorProgress> seen;
  const CollisionDetectorNet with =
      CollisionDetectorNet::train(few, K, o, "", [&](const DetectorProgress& p) { seen.push_back(p); });
  const double with_pretrain = accuracy(with);
  // here 78.6% -> 88.7% on the fresh codes
  EXPECT_GT(with_pretrain, without + 0.03) << "without " << without << ", with " << with_pretrain;
  // 4 pretraining epochs first (their MSE falls), then the 30 labelled ones.
  ASSERT_EQ(seen.size(), 34u);
  for (int e = 0; e < 4; ++e) {
    EXPECT_TRUE(seen[size_t(e)].pretraining);
    EXPECT_EQ(seen[size_t(e)].epoch, e + 1);
    EXPECT_EQ(seen[size_t(e)].epochs, 4);
  }
  EXPECT_LT(seen[3].loss, 0.5 * seen[0].loss);
  EXPECT_FALSE(seen[4].pretraining);
  EXPECT_EQ(seen[4].epoch, 1);
  EXPECT_FALSE(with.options().pretrain_codes);  // not stored with the detector
  EXPECT_FALSE(with.options().pretrain_targets);

  // Reproducible; resumed from a labelled epoch or after an interrupted pretraining: the same.
  EXPECT_TRUE(same(CollisionDetectorNet::train(few, K, o).predict(fresh.zall), with.predict(fresh.zall)));
  TempDir d;
  const std::string ck = d.file("pretrain.ckpt");
  EXPECT_THROW(CollisionDetectorNet::train(few, K, o, ck,
                                           [](const DetectorProgress& p) {
                                             if (p.pretraining && p.epoch == 2) throw Stop{};
                                           }),
               Stop);
  EXPECT_FALSE(fs::exists(ck));
  EXPECT_THROW(CollisionDetectorNet::train(few, K, o, ck,
                                           [](const DetectorProgress& p) {
                                             if (!p.pretraining && p.epoch == 3) throw Stop{};
                                           }),
               Stop);
  ASSERT_TRUE(fs::exists(ck));
  int pre_epochs = 0;
  const CollisionDetectorNet resumed = CollisionDetectorNet::train(
      few, K, o, ck, [&](const DetectorProgress& p) { pre_epochs += p.pretraining; });
  EXPECT_EQ(pre_epochs, 0);  // the checkpoint has the pretrained weights
  EXPECT_TRUE(same(resumed.predict(fresh.zall), with.predict(fresh.zall)));
  // The checkpoint belongs to this pretraining set.
  DetectorNetOptions other = o;
  MatrixXfR shifted = forms(codes);
  shifted.array() += 0.25f;
  other.pretrain_targets = std::make_shared<const MatrixXfR>(shifted);
  EXPECT_THROW(CollisionDetectorNet::train(few, K, other, ck), Error);

  // Typed errors: rows that differ, non-finite values, no columns, bad epochs or batch, a
  // warm start, codes of another width.
  DetectorNetOptions bad = o;
  bad.pretrain_targets = std::make_shared<const MatrixXfR>(forms(codes).topRows(100));
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
  MatrixXfR nan = forms(codes);
  nan(7, 1) = std::numeric_limits<float>::quiet_NaN();
  bad.pretrain_targets = std::make_shared<const MatrixXfR>(nan);
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
  bad.pretrain_targets = std::make_shared<const MatrixXfR>(MatrixXfR(codes.rows(), 0));
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
  bad = o;
  bad.pretrain_epochs = 0;
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
  bad = o;
  bad.pretrain_batch = 0;
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
  bad = o;
  with.save(d.file("init.pt"));
  bad.init = d.file("init.pt");
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
  bad = o;
  bad.pretrain_codes = std::make_shared<const MatrixXfR>(MatrixXfR::Zero(codes.rows(), 5));
  EXPECT_THROW(CollisionDetectorNet::train(few, K, bad), InvalidArgument);
}
