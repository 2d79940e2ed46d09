// The cascade (nn/cascade.h) on the pinched tube's pose space: outside its band it answers as
// the network, inside as exact detection of the decoded mesh (checked against detect() of
// every decoded code, an independent path: the cascade asks collides()); its deferred count
// and errors are apply_deferral_band's; [0, inf) is exact detection, lo == hi the network at
// a threshold; threads do not change answers; bad bands and codes are refused.
#include <gtest/gtest.h>

#include <limits>

#include "../common/tube_model.h"
#include "collision/self_collision.h"
#include "data/samples.h"
#include "mesh/errors.h"
#include "nn/cascade.h"
#include "nn/detector.h"

using namespace lcol;

namespace {

using Labels = Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>;

struct Fixture {
  test::TubeModel tube = test::tube_model();
  MatrixXfR Z;
  Labels truth;
  CollisionDetectorNet net;
  Fixture() {
    const PoseSpace& space = tube.space;
    Z = space.box().sample(21, 0, 300);
    const SelfCollisionDetector exact(space.faces(), space.reference());
    const std::vector<Vertices> meshes = space.decode(Z);
    truth.resize(Z.rows());
    CollisionRequest req;
    req.compute_depth = req.compute_energy = false;
    for (Eigen::Index i = 0; i < Z.rows(); ++i) truth[i] = exact.detect(meshes[size_t(i)], req).colliding();
    // A small classify-only detector on the first 200 codes (the tube's energies are tiny).
    const int K = space.embedding().z0();
    LabelledSamples s;
    s.zall = Z.topRows(200);
    s.domain_energy = MatrixXfR::Zero(200, K);
    s.energy = Eigen::VectorXd::Zero(200);
    s.pairs = truth.head(200).cast<int>();
    s.colliding = truth.head(200);
    DetectorNetOptions o;
    o.cse_hidden = {32, 16};
    o.cp_hidden = {16};
    o.classifier_hidden = {8};
    o.epochs = 30;
    o.batch = 16;
    o.lr = 1e-2;
    o.variant = DetectorVariant::Entropy;
    net = CollisionDetectorNet::train(s, K, o);
  }
};

const Fixture& fixture() {
  static const Fixture f;
  return f;
}

}  // namespace

TEST(Cascade, NetworkOutsideTheBandExactInsideAsApplyDeferralBandCounts) {
  const Fixture& f = fixture();
  const Eigen::Index M = f.Z.rows();
  const int colliding = f.truth.cast<int>().sum();
  ASSERT_GT(colliding, 0);
  ASSERT_LT(colliding, M);
  const Eigen::VectorXf p = f.net.probabilities(f.Z);
  // A band around 0.5 holding some but not all codes.
  const double lo = 0.2, hi = 0.8;
  CascadeOptions o;
  o.lo = lo;
  o.hi = hi;
  const CascadeDetector cascade(f.net, f.tube.space, o);
  const CascadeResult r = cascade.detect(f.Z);
  ASSERT_EQ(r.probability.size(), M);
  EXPECT_EQ(r.probability, p);
  std::int64_t deferred = 0, fp = 0, fn = 0;
  for (Eigen::Index i = 0; i < M; ++i) {
    const bool in = p[i] >= lo && p[i] < hi;
    EXPECT_EQ(r.deferred[i] != 0, in) << i;
    if (in) EXPECT_EQ(r.colliding[i], f.truth[i]) << "deferred code " << i << " answered wrongly";
    else EXPECT_EQ(r.colliding[i] != 0, p[i] >= hi) << i;
    deferred += in;
    fp += r.colliding[i] && !f.truth[i];
    fn += !r.colliding[i] && f.truth[i];
  }
  // The band must hold some codes but not all, or the checks above prove nothing.
  ASSERT_GT(deferred, 0);
  ASSERT_LT(deferred, M);
  EXPECT_EQ(r.deferred_count, deferred);
  const DeferralOutcome a = apply_deferral_band(p, f.truth, lo, hi);
  EXPECT_EQ(a.deferred, deferred);
  EXPECT_EQ(a.fp, fp);
  EXPECT_EQ(a.fn, fn);
  EXPECT_GE(r.network_seconds, 0.0);
  EXPECT_GE(r.exact_seconds, 0.0);
  std::printf("band [%.1f, %.1f): %lld of %lld deferred, fp %lld, fn %lld\n", lo, hi, (long long)deferred,
              (long long)M, (long long)fp, (long long)fn);
  // Two threads: the same answers.
  o.threads = 2;
  const CascadeResult r2 = CascadeDetector(f.net, f.tube.space, o).detect(f.Z);
  EXPECT_EQ(r2.colliding, r.colliding);
  EXPECT_EQ(r2.deferred, r.deferred);
}

TEST(Cascade, WholeBandIsExactDetectionEmptyBandIsTheNetwork) {
  const Fixture& f = fixture();
  CascadeOptions all;
  all.hi = std::numeric_limits<double>::infinity();
  const CascadeResult e = CascadeDetector(f.net, f.tube.space, all).detect(f.Z);
  EXPECT_EQ(e.deferred_count, f.Z.rows());
  EXPECT_EQ(e.colliding, f.truth);
  CascadeOptions none;
  none.lo = none.hi = 0.5;
  const CascadeResult n = CascadeDetector(f.net, f.tube.space, none).detect(f.Z);
  EXPECT_EQ(n.deferred_count, 0);
  const Eigen::VectorXf p = f.net.probabilities(f.Z);
  for (Eigen::Index i = 0; i < f.Z.rows(); ++i) EXPECT_EQ(n.colliding[i] != 0, p[i] >= 0.5f) << i;
  // No rows: empty answers.
  const CascadeResult z = CascadeDetector(f.net, f.tube.space, all).detect(MatrixXfR(0, f.Z.cols()));
  EXPECT_EQ(z.colliding.size(), 0);
  EXPECT_EQ(z.deferred_count, 0);
}

TEST(Cascade, BadBandsThreadsAndCodesAreRefused) {
  const Fixture& f = fixture();
  CascadeOptions o;
  o.lo = 0.6;
  o.hi = 0.4;
  EXPECT_THROW(CascadeDetector(f.net, f.tube.space, o), InvalidArgument);
  o.lo = -0.1;
  o.hi = 0.5;
  EXPECT_THROW(CascadeDetector(f.net, f.tube.space, o), InvalidArgument);
  o.lo = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(CascadeDetector(f.net, f.tube.space, o), InvalidArgument);
  o.lo = 0.1;
  o.threads = 0;
  EXPECT_THROW(CascadeDetector(f.net, f.tube.space, o), InvalidArgument);
  o.threads = 1;
  const CascadeDetector c(f.net, f.tube.space, o);
  EXPECT_THROW(c.detect(MatrixXfR::Zero(2, f.Z.cols() + 1)), InvalidArgument);
}
