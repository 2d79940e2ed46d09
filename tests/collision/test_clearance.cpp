// Clearance (collision/clearance.h) against a brute-force reading of its definition.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <string>

#include "collision/clearance.h"
#include "mesh/errors.h"

using namespace lcol;

namespace {

Vertices random_points(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  Vertices V(n, 3);
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < 3; ++c) V(i, c) = u(rng) * (c == 1 ? 2.0 : 0.5);  // extent 4 along y
  return V;
}

// min |V_i - V_j| over all i < j among `pts` with |R_i - R_j| > tau.
double brute(const Vertices& R, const Vertices& V, const std::vector<int>& pts, double tau) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t a = 0; a < pts.size(); ++a)
    for (size_t b = a + 1; b < pts.size(); ++b)
      if ((R.row(pts[a]) - R.row(pts[b])).norm() > tau)
        best = std::min(best, (V.row(pts[a]) - V.row(pts[b])).norm());
  return best;
}

}  // namespace

TEST(Clearance, AllVerticesMatchBruteForce) {
  const Vertices R = random_points(80, 1);
  const ClearanceEvaluator ce(R, {1000, 0.2});  // P >= #V: every vertex
  ASSERT_EQ(ce.points().size(), 80u);
  std::vector<int> all(80);
  for (int i = 0; i < 80; ++i) all[size_t(i)] = i;
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g(0, 0.3);
  for (int t = 0; t < 5; ++t) {
    Vertices V = R;
    for (int i = 0; i < V.rows(); ++i)
      for (int c = 0; c < 3; ++c) V(i, c) += g(rng);
    const double h = (R.colwise().maxCoeff() - R.colwise().minCoeff()).maxCoeff();
    EXPECT_NEAR(ce.clearance(V), brute(R, V, all, 0.2 * h), 1e-12);
  }
  // The reference itself: its closest retained pair is farther than the exclusion radius.
  const double h = (R.colwise().maxCoeff() - R.colwise().minCoeff()).maxCoeff();
  EXPECT_GT(ce.clearance(R), 0.2 * h);
}

TEST(Clearance, FarthestPointOrderInvariancesAndLipschitz) {
  const Vertices R = random_points(300, 3);
  const ClearanceEvaluator ce(R, {40, 0.1});
  const std::vector<int>& p = ce.points();
  ASSERT_EQ(p.size(), 40u);
  EXPECT_EQ(p[0], 0);
  // Each next point is (one of) the farthest from the ones chosen before it.
  for (size_t k = 1; k < p.size(); ++k) {
    auto dist = [&](int v) {
      double d = std::numeric_limits<double>::infinity();
      for (size_t j = 0; j < k; ++j) d = std::min(d, (R.row(v) - R.row(p[j])).norm());
      return d;
    };
    double far = 0;
    for (int v = 0; v < R.rows(); ++v) far = std::max(far, dist(v));
    EXPECT_DOUBLE_EQ(dist(p[k]), far) << "point " << k;
  }
  const double h = (R.colwise().maxCoeff() - R.colwise().minCoeff()).maxCoeff();
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0, 0.2);
  Vertices V = R;
  for (int i = 0; i < V.rows(); ++i)
    for (int c = 0; c < 3; ++c) V(i, c) += g(rng);
  const double c0 = ce.clearance(V);
  EXPECT_NEAR(c0, brute(R, V, p, 0.1 * h), 1e-12);
  // Rigid motions do not change it.
  const Eigen::Matrix3d Q = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  Vertices M = (V * Q.transpose()).rowwise() + Eigen::RowVector3d(5, -2, 1);
  EXPECT_NEAR(ce.clearance(M), c0, 1e-12);
  // Moving one vertex by delta changes every pair distance, hence the minimum, by at most delta.
  for (int t = 0; t < 20; ++t) {
    Vertices W = V;
    const int v = p[size_t(t) % p.size()];
    W.row(v) += Eigen::RowVector3d(g(rng), g(rng), g(rng)) * 0.1;
    const double delta = (W.row(v) - V.row(v)).norm();
    EXPECT_LE(std::abs(ce.clearance(W) - c0), delta + 1e-12);
  }
}

TEST(Clearance, BadInputsAreTypedErrors) {
  const Vertices R = random_points(30, 5);
  EXPECT_THROW(ClearanceEvaluator(R, {1, 0.1}), InvalidArgument);
  EXPECT_THROW(ClearanceEvaluator(R, {10, -1}), InvalidArgument);
  EXPECT_THROW(ClearanceEvaluator(R, {10, std::nan("")}), InvalidArgument);
  EXPECT_THROW(ClearanceEvaluator(R, {10, 2.0}), InvalidArgument);  // nothing that far apart
  // The shared option check names its caller and the values it refused.
  EXPECT_NO_THROW(check_clearance_options({2, 0.0}, "ctx"));
  EXPECT_THROW(check_clearance_options({2, std::numeric_limits<double>::infinity()}, "ctx"), InvalidArgument);
  try {
    check_clearance_options({1, 0.5}, "file.h5");
    ADD_FAILURE() << "points = 1 accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("file.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("got 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ClearanceEvaluator(Vertices(1, 3), {}), InvalidArgument);
  Vertices bad = R;
  bad(3, 1) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(ClearanceEvaluator(bad, {}), InvalidArgument);
  const ClearanceEvaluator ce(R, {10, 0.1});
  EXPECT_THROW(ce.clearance(random_points(31, 6)), TopologyError);
  Vertices nanv = R;
  nanv(ce.points()[2], 0) = std::nan("");
  EXPECT_THROW(ce.clearance(nanv), InvalidArgument);
}
