// ACAP features and reconstruction: known values, exact round trips, consistency of large
// twists, scaling, bad input.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <filesystem>

#include "acap/features.h"
#include "mesh/errors.h"
#include "mesh/family.h"

using namespace lcol;

namespace {

// Closed-ish tube: `rings` rings of `seg` vertices along z in [0, length], radius 1, capped
// by two fan centres so that every vertex has a full 1-ring.
TriMesh tube(int rings, int seg, double length) {
  TriMesh m;
  m.V.resize(rings * seg + 2, 3);
  for (int r = 0; r < rings; ++r)
    for (int s = 0; s < seg; ++s) {
      const double a = 2 * M_PI * s / seg;
      m.V.row(r * seg + s) << std::cos(a), std::sin(a), length * r / (rings - 1);
    }
  const int b = rings * seg, t = b + 1;
  m.V.row(b) << 0, 0, -0.3;
  m.V.row(t) << 0, 0, length + 0.3;
  std::vector<Eigen::Vector3i> f;
  for (int r = 0; r + 1 < rings; ++r)
    for (int s = 0; s < seg; ++s) {
      const int a0 = r * seg + s, a1 = r * seg + (s + 1) % seg, b0 = a0 + seg, b1 = a1 + seg;
      f.emplace_back(a0, a1, b1);
      f.emplace_back(a0, b1, b0);
    }
  for (int s = 0; s < seg; ++s) {
    f.emplace_back(b, (s + 1) % seg, s);
    f.emplace_back(t, (rings - 1) * seg + s, (rings - 1) * seg + (s + 1) % seg);
  }
  m.F.resize(int(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.F.row(int(i)) = f[i].transpose();
  return m;
}

Vertices twist(const Vertices& V, double total, double length) {
  Vertices W = V;
  for (int i = 0; i < V.rows(); ++i) {
    const double a = total * std::clamp(V(i, 2) / length, 0.0, 1.0);
    W(i, 0) = std::cos(a) * V(i, 0) - std::sin(a) * V(i, 1);
    W(i, 1) = std::sin(a) * V(i, 0) + std::cos(a) * V(i, 1);
  }
  return W;
}

double rel_rms(const Vertices& a, const Vertices& b) {
  const double diag = (a.colwise().maxCoeff() - a.colwise().minCoeff()).norm();
  return std::sqrt((a - b).rowwise().squaredNorm().mean()) / diag;
}

}  // namespace

TEST(Deformation, ReferenceHasIdentityAndRigidMotionHasItsRotation) {
  const TriMesh m = tube(8, 12, 4.0);
  const DeformationModel model(m.F, m.V);
  const Gradients T0 = model.gradients(m.V);
  for (int i = 0; i < T0.rows(); ++i)
    for (int k = 0; k < 9; ++k) EXPECT_NEAR(T0(i, k), k % 4 == 0 ? 1.0 : 0.0, 1e-12);
  const Eigen::Matrix3d R = Eigen::AngleAxisd(2.5, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Vertices W = ((m.V * R.transpose()).rowwise() + Eigen::RowVector3d(5, -1, 2)).eval();
  const AcapFeatures X = acap_from_gradients_principal(model.gradients(W));
  const Eigen::Vector3d expect = 2.5 * Eigen::Vector3d(1, 2, 3).normalized();
  for (int i = 0; i < X.rows(); ++i) {
    EXPECT_NEAR((X.row(i).head<3>().transpose() - expect).norm(), 0, 1e-9);
    // S = I
    EXPECT_NEAR(X(i, 3), 1, 1e-9);
    EXPECT_NEAR(X(i, 4), 0, 1e-9);
    EXPECT_NEAR(X(i, 8), 1, 1e-9);
  }
  // Uniform scaling: S = 2 I, no rotation.
  const AcapFeatures Y = acap_from_gradients_principal(model.gradients(2.0 * m.V));
  for (int i = 0; i < Y.rows(); ++i) {
    EXPECT_NEAR(Y.row(i).head<3>().norm(), 0, 1e-9);
    EXPECT_NEAR(Y(i, 3), 2, 1e-9);
    EXPECT_NEAR(Y(i, 6), 2, 1e-9);
    EXPECT_NEAR(Y(i, 8), 2, 1e-9);
  }
}

TEST(Acap, TwistedCylinderVariesSmoothlyAndReconstructsExactly) {
  const double length = 6.0, total = 1.6 * M_PI;  // more than pi along the tube
  const TriMesh m = tube(40, 16, length);
  const DeformationModel model(m.F, m.V);
  const std::vector<Vertices> poses = {twist(m.V, total * 0.5, length), twist(m.V, total, length)};
  const auto X = acap_features(model, poses);
  ASSERT_EQ(X.size(), 2u);
  // Rotation about z: r = (0, 0, angle) with the angle growing along the tube past pi.
  const AcapFeatures& x = X[1];
  // Ring means of the z component grow monotonically with the twist, past pi (the polar
  // rotation also carries the shear of the twist, so single values deviate a little).
  double max_z = 0, prev = -1;
  for (int r = 0; r < 40; ++r) {
    double mean = 0;
    for (int s = 0; s < 16; ++s) mean += x(r * 16 + s, 2) / 16;
    EXPECT_NEAR(mean, total * m.V(r * 16, 2) / length, 0.3) << "ring " << r;
    EXPECT_GT(mean, prev) << "ring " << r;
    prev = mean;
    max_z = std::max(max_z, mean);
  }
  EXPECT_GT(max_z, M_PI + 1.0);
  // Neighbours agree: no representation jump (one would differ by about 2 pi; the real
  // rotations of neighbours differ by far less than pi, also at the clamped end ring).
  const auto& off = model.ring_offsets();
  const auto& nb = model.ring_neighbours();
  for (int i = 0; i < x.rows(); ++i)
    for (int s = off[i]; s < off[i + 1]; ++s)
      EXPECT_LT((x.row(i).head<3>() - x.row(nb[s]).head<3>()).norm(), 2.0)
          << i << " " << nb[s] << " " << x.row(i) << " | " << x.row(nb[s]);
  // The principal logarithm alone flips past pi: the consistency step is what prevents it.
  const AcapFeatures principal = acap_from_gradients_principal(model.gradients(poses[1]));
  double worst_jump = 0;
  for (int i = 0; i < principal.rows(); ++i)
    for (int s = off[i]; s < off[i + 1]; ++s)
      worst_jump = std::max(worst_jump, (principal.row(i).head<3>() - principal.row(nb[s]).head<3>()).norm());
  EXPECT_GT(worst_jump, 4.0);
  // Exact reconstruction from the features (centroid of the input).
  for (size_t p = 0; p < poses.size(); ++p) {
    const Vec3 c = poses[p].colwise().mean().transpose();
    EXPECT_LT(rel_rms(poses[p], model.reconstruct(gradients_from_acap(X[p]), c)), 1e-10);
  }
}

TEST(Acap, RealFamiliesRoundTripBelow1e9) {
  for (const std::string name : {"scape", "vlasic-samba"}) {
    const std::string dir = std::string(LCOL_SHARED_DATA) + "/" + name;
    if (!std::filesystem::exists(dir)) continue;
    MeshFamily fam = load_family(dir);
    if (name == "vlasic-samba") fam.poses.resize(30);  // keep the suite fast
    const DeformationModel model(fam.F, fam.poses[0]);
    const auto X = acap_features(model, fam.poses);
    double worst = 0;
    for (size_t p = 0; p < fam.poses.size(); ++p) {
      const Vec3 c = fam.poses[p].colwise().mean().transpose();
      worst = std::max(worst, rel_rms(fam.poses[p], model.reconstruct(gradients_from_acap(X[p]), c)));
    }
    EXPECT_LT(worst, 1e-9) << name;
  }
}

TEST(Acap, ScalingMapsDataIntoRangeAndBack) {
  const TriMesh m = tube(10, 10, 3.0);
  const DeformationModel model(m.F, m.V);
  std::vector<Vertices> poses;
  for (int k = 0; k < 5; ++k) poses.push_back(twist(m.V, 0.3 * k, 3.0) * (1.0 + 0.1 * k));
  const auto X = acap_features(model, poses);
  const FeatureScaling s = FeatureScaling::fit(X);
  for (const auto& x : X) {
    const Eigen::VectorXf y = s.scale(x);
    EXPECT_LE(y.maxCoeff(), 0.95f + 1e-6f);
    EXPECT_GE(y.minCoeff(), -0.95f - 1e-6f);
    const AcapFeatures back = s.unscale(y);
    EXPECT_LT((back - x).cwiseAbs().maxCoeff(), 1e-5);
  }
  EXPECT_THROW(s.unscale(Eigen::VectorXf::Zero(7)), InvalidArgument);
}

// A dimension constant up to rounding (the stretch of a rigidly skinned vertex) must not
// turn a new pose's rounding there into a huge encoder input: it maps to 0 and back to its
// value, and values far outside the fitted range are clamped.
TEST(Acap, ScalingIgnoresRoundingLevelRangesAndClampsFarValues) {
  AcapFeatures a = AcapFeatures::Zero(2, 9), b = a;
  a.col(3).setConstant(1.0);
  b.col(3).setConstant(1.0 + 2.5e-13);  // vertex stretch s00: constant but for rounding
  a(1, 0) = -0.5, b(1, 0) = 0.5;         // a real range: r0 of vertex 1
  const FeatureScaling s = FeatureScaling::fit({a, b});
  AcapFeatures x = a;
  x(0, 3) = 1.001;  // the same pose 0.1% larger: s00 moves by 1e-3
  x(1, 0) = 40.0;   // far beyond the training range of r0
  const Eigen::VectorXf y = s.scale(x);
  EXPECT_EQ(y[3], 0.0f);
  EXPECT_EQ(y[9 + 3], 0.0f);
  EXPECT_FLOAT_EQ(y[9], float(FeatureScaling::kScaledLimit));
  EXPECT_LE(y.cwiseAbs().maxCoeff(), float(FeatureScaling::kScaledLimit));
  const AcapFeatures back = s.unscale(s.scale(a));
  EXPECT_EQ(back(0, 3), 1.0);
  EXPECT_NEAR(back(1, 0), -0.5, 1e-6);
}

TEST(Acap, BadInputIsRejected) {
  TriMesh m = tube(6, 8, 2.0);
  const DeformationModel model(m.F, m.V);
  EXPECT_THROW(model.gradients(Vertices::Zero(5, 3)), TopologyError);
  EXPECT_THROW(model.reconstruct(Gradients::Zero(5, 9)), InvalidArgument);
  // A vertex on top of its whole 1-ring has no fit; a mesh of zero-area triangles no weights.
  Vertices collapsed = m.V;
  const int c = 2 * 8 + 3;  // an interior vertex of ring 2
  for (int f = 0; f < m.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (m.F(f, k) == c)
        for (int l = 0; l < 3; ++l) collapsed.row(m.F(f, l)) = m.V.row(c);
  try {
    DeformationModel bad(m.F, collapsed);
    ADD_FAILURE() << "a collapsed 1-ring was accepted";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("vertex 19 (from 0) coincides with every vertex of its 1-ring"),
              std::string::npos)
        << e.what();
  }
  Vertices line = m.V;
  for (int i = 0; i < line.rows(); ++i) line.row(i) << i, 2.0 * i, 0.5 * i;
  EXPECT_THROW(DeformationModel(m.F, line), InvalidArgument);
  Gradients nan = model.gradients(m.V);
  nan(3, 4) = std::nan("");
  EXPECT_THROW(acap_from_gradients_principal(nan), InvalidArgument);
}

// A scan's collapsed triangles in the reference pose (a vertex on the opposite edge, two
// vertices at one point) add no cotangent weight; the model still inverts its own fit, so
// poses with and without the collapse round-trip exactly and the reference has zero features.
TEST(Acap, ZeroAreaReferenceTrianglesRoundTripExactly) {
  const double length = 3.0;
  const TriMesh m = tube(10, 12, length);
  Vertices ref = m.V;
  const int on_edge = 3 * 12 + 5, b = 3 * 12 + 4, c = 4 * 12 + 5;  // faces (b, on_edge, c) exist
  ref.row(on_edge) = 0.5 * (m.V.row(b) + m.V.row(c));
  const int dup = 6 * 12 + 2;
  ref.row(dup) = m.V.row(dup + 1);
  int zero_area = 0, slivers = 0;  // exactly zero; below 1e-12 of the squared edge (rounding)
  for (int f = 0; f < m.F.rows(); ++f) {
    const Vec3 e1 = ref.row(m.F(f, 1)) - ref.row(m.F(f, 0)), e2 = ref.row(m.F(f, 2)) - ref.row(m.F(f, 0));
    const double area2 = e1.cross(e2).norm();
    zero_area += area2 == 0;
    slivers += area2 > 0 && area2 < 1e-12 * e1.squaredNorm();
  }
  ASSERT_EQ(zero_area + slivers, 3);  // one at the edge vertex, two at the duplicate
  ASSERT_GE(zero_area, 2);
  const DeformationModel model(m.F, ref);
  const std::vector<Vertices> poses = {ref, m.V, twist(m.V, 1.2, length), twist(ref, -0.8, length) * 1.3};
  const auto X = acap_features(model, poses);
  // The reference: identity everywhere (r = 0, S = I: s00 = s11 = s22 = 1).
  Eigen::Matrix<double, 1, 9> identity;
  identity << 0, 0, 0, 1, 0, 0, 1, 0, 1;
  EXPECT_LT((X[0].rowwise() - identity).cwiseAbs().maxCoeff(), 1e-9);
  for (size_t p = 0; p < poses.size(); ++p) {
    ASSERT_TRUE(X[p].allFinite()) << p;
    const Vec3 centroid = poses[p].colwise().mean().transpose();
    EXPECT_LT(rel_rms(poses[p], model.reconstruct(gradients_from_acap(X[p]), centroid)), 1e-10) << p;
  }
}

namespace {

// Rows [0, a.rows) of a, then b's rows with b's faces shifted.
TriMesh join(const TriMesh& a, const TriMesh& b) {
  TriMesh m;
  m.V.resize(a.V.rows() + b.V.rows(), 3);
  m.V << a.V, b.V;
  m.F.resize(a.F.rows() + b.F.rows(), 3);
  m.F << a.F, (b.F.array() + int(a.V.rows())).matrix();
  return m;
}

}  // namespace

TEST(Acap, SeveralComponentsAreLinkedAndRoundTripExactly) {
  // Three components: a tube split across its middle ring into two halves whose seam
  // vertices coincide in the reference, and a second tube beside it. Without the links the
  // gradients leave two of the three translations free.
  const int rings = 10, seg = 12;
  TriMesh split = tube(rings, seg, 4.0);
  const int mid = rings / 2, first_copy = int(split.V.rows());
  split.V.conservativeResize(split.V.rows() + seg, 3);
  for (int s = 0; s < seg; ++s) split.V.row(first_copy + s) = split.V.row(mid * seg + s);
  for (int f = 0; f < split.F.rows(); ++f) {
    bool upper = false;
    for (int k = 0; k < 3; ++k) {
      const int v = split.F(f, k);
      upper = upper || (v < rings * seg && v / seg > mid) || v == rings * seg + 1;
    }
    if (!upper) continue;
    for (int k = 0; k < 3; ++k)
      if (split.F(f, k) < rings * seg && split.F(f, k) / seg == mid)
        split.F(f, k) = first_copy + split.F(f, k) % seg;
  }
  TriMesh other = tube(6, 8, 2.0);
  other.V.col(0).array() += 3.5;
  const TriMesh m = join(split, other);
  const DeformationModel connected(other.F, other.V);
  EXPECT_EQ(connected.num_links(), 0);
  const DeformationModel model(m.F, m.V);
  EXPECT_GT(model.num_links(), 0);
  // Every vertex is reached from vertex 0 through the fit's ring graph.
  const auto& off = model.ring_offsets();
  const auto& nb = model.ring_neighbours();
  std::vector<char> seen(m.V.rows(), 0);
  std::vector<int> queue = {0};
  seen[0] = 1;
  for (size_t h = 0; h < queue.size(); ++h)
    for (int s = off[queue[h]]; s < off[queue[h] + 1]; ++s)
      if (!seen[nb[s]]) seen[nb[s]] = 1, queue.push_back(nb[s]);
  EXPECT_EQ(queue.size(), size_t(m.V.rows()));
  // Poses: the halves pulled apart and turned, the second tube moved and turned.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  std::vector<Vertices> poses;
  for (int k = 1; k <= 3; ++k) {
    Vertices W = m.V;
    const int nsplit = int(split.V.rows());
    for (int i = 0; i < nsplit; ++i) {
      const bool upper = i >= first_copy || (i < rings * seg && i / seg > mid) || i == rings * seg + 1;
      if (upper) W.row(i) += Eigen::RowVector3d(0.1 * k, -0.2 * k, 0.6 * k);
    }
    const Eigen::Matrix3d Rk = Eigen::AngleAxisd(0.4 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix() * R;
    for (int i = nsplit; i < W.rows(); ++i)
      W.row(i) = (Rk * m.V.row(i).transpose()).transpose() + Eigen::RowVector3d(k, 2.0 * k, -k);
    poses.push_back(W);
  }
  const auto X = acap_features(model, poses);
  for (size_t p = 0; p < poses.size(); ++p) {
    const Vec3 c = poses[p].colwise().mean().transpose();
    EXPECT_LT(rel_rms(poses[p], model.reconstruct(gradients_from_acap(X[p]), c)), 1e-9) << p;
  }
}

TEST(Acap, ANewPoseTakesTheBranchOfItsTrainingNeighbours) {
  // A bent tube turned about z in steps of 18 degrees, a full turn: along the training set's
  // spanning tree the seed's rotation grows past pi on one side of the turn, while the
  // principal log of such a pose alone flips by 2 pi. Each training pose, featurised alone
  // against the training ranges, must get the training set's own features.
  const double length = 4.0;
  const TriMesh m = tube(12, 10, length);
  Vertices bent = twist(m.V, 0.8, length);
  for (int i = 0; i < bent.rows(); ++i) bent(i, 0) += 0.05 * bent(i, 2) * bent(i, 2);
  const DeformationModel model(m.F, m.V);
  std::vector<Vertices> poses;
  for (int k = 0; k < 20; ++k) {
    const Eigen::Matrix3d R = Eigen::AngleAxisd(2 * M_PI * k / 20, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    poses.push_back(bent * R.transpose());
  }
  const auto X = acap_features(model, poses);
  const FeatureScaling s = FeatureScaling::fit(X);
  int flipped_alone = 0;
  for (size_t p = 0; p < poses.size(); ++p) {
    const AcapFeatures alone = acap_features(model, {poses[p]})[0];
    flipped_alone += (alone - X[p]).cwiseAbs().maxCoeff() > 1.0;
    const AcapFeatures like = acap_features_like(model, poses[p], s);
    EXPECT_LT((like - X[p]).cwiseAbs().maxCoeff(), 1e-9) << "pose " << p;
  }
  EXPECT_GE(flipped_alone, 3);  // the case is real: without the ranges, 3 of the 20 flip
  EXPECT_THROW(acap_features_like(model, poses[0], FeatureScaling{}), InvalidArgument);
}
