#include "acap/features.h"

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <queue>

#include "mesh/errors.h"

namespace lcol {

namespace {

// GCC 12 warns, falsely, that copying the singular values of a fixed-size JacobiSVD reads
// uninitialised storage (Eigen sets them in compute()); the warning is silenced here only.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
void polar(const Eigen::Matrix3d& T, Eigen::Matrix3d& R, Eigen::Matrix3d& S) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(T, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d U = svd.matrixU();
  const Eigen::Matrix3d W = svd.matrixV();
  Eigen::Vector3d sig = svd.singularValues();
  if ((U * W.transpose()).determinant() < 0) {
    U.col(2) *= -1;
    sig[2] *= -1;
  }
  R = U * W.transpose();
  S = W * sig.asDiagonal() * W.transpose();
}
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

Eigen::Vector3d rotation_log(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d rotation_exp(const Eigen::Vector3d& r) {
  const double th = r.norm();
  if (!(th > 0)) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(th, r / th).toRotationMatrix();
}

// The representation (|r| + 2 pi k) r/|r| closest to `target`.
Eigen::Vector3d closest_representation(const Eigen::Vector3d& r, const Eigen::Vector3d& target) {
  const double th = r.norm();
  if (!(th > 1e-12)) {
    // Identity: the candidates are 2 pi k along any axis; take the target's axis.
    const double t = target.norm();
    if (t < M_PI) return Eigen::Vector3d::Zero();
    const double k = std::round(t / (2 * M_PI));
    return target / t * (2 * M_PI * k);
  }
  const Eigen::Vector3d n = r / th;
  // (th + 2 pi k) n closest to target: k = round((n.target - th) / 2 pi).
  const double k = std::round((n.dot(target) - th) / (2 * M_PI));
  return (th + 2 * M_PI * k) * n;
}

// The vertex each pose's rotation walk starts from: options.seed_vertex, or the vertex
// nearest to the reference's centroid.
int seed_vertex(const DeformationModel& model, const AcapDatasetOptions& options) {
  int seed = options.seed_vertex;
  if (seed < 0) {
    const Eigen::RowVector3d c = model.reference().colwise().mean();
    (model.reference().rowwise() - c).rowwise().squaredNorm().minCoeff(&seed);
  }
  if (seed >= model.num_vertices())
    throw InvalidArgument("ACAP: seed vertex " + std::to_string(seed) + " >= #V");
  return seed;
}

}  // namespace

AcapFeatures acap_from_gradients_principal(const Gradients& T) {
  AcapFeatures X(T.rows(), 9);
  for (Eigen::Index i = 0; i < T.rows(); ++i) {
    Eigen::Matrix3d Ti;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Ti(r, c) = T(i, 3 * r + c);
    if (!Ti.allFinite())
      throw InvalidArgument("ACAP: deformation gradient of vertex " + std::to_string(i) +
                            " is not finite");
    Eigen::Matrix3d R, S;
    polar(Ti, R, S);
    const Eigen::Vector3d r = rotation_log(R);
    X.row(i) << r[0], r[1], r[2], S(0, 0), S(0, 1), S(0, 2), S(1, 1), S(1, 2), S(2, 2);
  }
  return X;
}

void make_rotations_consistent(AcapFeatures& X, const std::vector<int>& off,
                               const std::vector<int>& nb, int seed,
                               const Eigen::Vector3d& seed_reference) {
  const int nv = int(X.rows());
  if (int(off.size()) != nv + 1)
    throw InvalidArgument("ACAP: ring graph has " + std::to_string(off.size() - 1) +
                          " vertices, features " + std::to_string(nv));
  std::vector<char> fixed(nv, 0);
  auto rot = [&](int i) { return Eigen::Vector3d(X(i, 0), X(i, 1), X(i, 2)); };
  auto set = [&](int i, const Eigen::Vector3d& r) { X(i, 0) = r[0], X(i, 1) = r[1], X(i, 2) = r[2]; };
  std::vector<int> queue;
  queue.reserve(nv);
  // Several components: each gets its own seed (the first unvisited vertex after `seed`).
  for (int start = 0; start < nv; ++start) {
    const int s = start == 0 ? seed : start;
    if (fixed[s]) continue;
    set(s, closest_representation(rot(s), start == 0 ? seed_reference : Eigen::Vector3d::Zero()));
    fixed[s] = 1;
    queue.assign(1, s);
    for (size_t h = 0; h < queue.size(); ++h) {
      const int i = queue[h];
      for (int t = off[i]; t < off[i + 1]; ++t) {
        const int j = nb[t];
        if (fixed[j]) continue;
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        int n = 0;
        for (int u = off[j]; u < off[j + 1]; ++u)
          if (fixed[nb[u]]) mean += rot(nb[u]), ++n;
        set(j, closest_representation(rot(j), mean / n));
        fixed[j] = 1;
        queue.push_back(j);
      }
    }
  }
}

Gradients gradients_from_acap(const AcapFeatures& X) {
  Gradients T(X.rows(), 9);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Eigen::Matrix3d R = rotation_exp(Eigen::Vector3d(X(i, 0), X(i, 1), X(i, 2)));
    Eigen::Matrix3d S;
    S << X(i, 3), X(i, 4), X(i, 5), X(i, 4), X(i, 6), X(i, 7), X(i, 5), X(i, 7), X(i, 8);
    const Eigen::Matrix3d Ti = R * S;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) T(i, 3 * r + c) = Ti(r, c);
  }
  return T;
}

std::vector<AcapFeatures> acap_features(const DeformationModel& model,
                                        const std::vector<Vertices>& poses,
                                        const AcapDatasetOptions& options) {
  const int n = int(poses.size());
  const int nv = model.num_vertices();
  const int seed = seed_vertex(model, options);
  std::vector<Gradients> T(n);
  std::vector<AcapFeatures> X(n);
  for (int p = 0; p < n; ++p) {
    T[p] = model.gradients(poses[p]);
    X[p] = acap_from_gradients_principal(T[p]);
  }
  // Prim's minimum spanning tree over the poses (distance ||T_p - T_q||_F), rooted at a
  // virtual reference pose (T = I): poses are made consistent parents first.
  Gradients I = Gradients::Zero(nv, 9);
  I.col(0).setOnes(), I.col(4).setOnes(), I.col(8).setOnes();
  std::vector<double> best(n);
  std::vector<int> parent(n, -1);
  std::vector<char> done(n, 0);
  for (int p = 0; p < n; ++p) best[p] = (T[p] - I).squaredNorm();
  for (int it = 0; it < n; ++it) {
    int q = -1;
    for (int p = 0; p < n; ++p)
      if (!done[p] && (q < 0 || best[p] < best[q])) q = p;
    done[q] = 1;
    const Eigen::Vector3d ref = parent[q] < 0
                                    ? Eigen::Vector3d::Zero()
                                    : Eigen::Vector3d(X[parent[q]](seed, 0), X[parent[q]](seed, 1),
                                                      X[parent[q]](seed, 2));
    make_rotations_consistent(X[q], model.ring_offsets(), model.ring_neighbours(), seed, ref);
    for (int p = 0; p < n; ++p)
      if (!done[p]) {
        const double d = (T[p] - T[q]).squaredNorm();
        if (d < best[p]) best[p] = d, parent[p] = q;
      }
  }
  return X;
}

AcapFeatures acap_features_like(const DeformationModel& model, const Vertices& V,
                                const FeatureScaling& training, const AcapDatasetOptions& options) {
  const int nv = model.num_vertices();
  if (training.lo.size() != 9 * Eigen::Index(nv) || training.hi.size() != training.lo.size())
    throw InvalidArgument("ACAP: the training ranges have " + std::to_string(training.lo.size()) +
                          " values, expected 9 x " + std::to_string(nv));
  const int seed = seed_vertex(model, options);
  const AcapFeatures principal = acap_from_gradients_principal(model.gradients(V));
  // The seed's candidate representations: the one nearest the middle of its training range,
  // then (theta + 2 pi k) n for |k| <= 2 along its principal axis.
  const Eigen::Vector3d mid = 0.5 * (training.lo.segment<3>(9 * seed) + training.hi.segment<3>(9 * seed));
  const Eigen::Vector3d r(principal(seed, 0), principal(seed, 1), principal(seed, 2));
  Eigen::Vector3d axis = r;
  if (!(axis.norm() > 1e-12)) axis = mid;
  std::vector<Eigen::Vector3d> targets = {mid};
  if (axis.norm() > 1e-12) {
    const Eigen::Vector3d n = axis.normalized();
    const double th = r.norm();
    for (int k : {0, 1, -1, 2, -2}) targets.push_back((th + 2 * M_PI * k) * n);
  } else {
    targets.push_back(Eigen::Vector3d::Zero());
  }
  // Score: the squared scaled rotation coordinates summed over the vertices (0 at the middle
  // of each training range, 0.95^2 at its ends); the lowest wins, the first on ties.
  auto score = [&](const AcapFeatures& X) {
    double sum = 0;
    for (int i = 0; i < nv; ++i)
      for (int d = 0; d < 3; ++d) {
        const Eigen::Index k = 9 * Eigen::Index(i) + d;
        const double w = training.hi[k] - training.lo[k];
        if (!(w > 0)) continue;
        const double y = 1.9 * (X(i, d) - training.lo[k]) / w - 0.95;
        sum += y * y;
      }
    return sum;
  };
  AcapFeatures best;
  double best_score = std::numeric_limits<double>::infinity();
  std::vector<Eigen::Vector3d> tried;
  for (const Eigen::Vector3d& t : targets) {
    const Eigen::Vector3d seed_value = closest_representation(r, t);
    bool seen = false;
    for (const Eigen::Vector3d& u : tried) seen = seen || (u - seed_value).norm() < 1e-9;
    if (seen) continue;
    tried.push_back(seed_value);
    AcapFeatures X = principal;
    make_rotations_consistent(X, model.ring_offsets(), model.ring_neighbours(), seed, seed_value);
    const double sc = score(X);
    if (sc < best_score) best_score = sc, best = std::move(X);
  }
  return best;
}

FeatureScaling FeatureScaling::fit(const std::vector<AcapFeatures>& data) {
  if (data.empty()) throw InvalidArgument("FeatureScaling::fit: no data");
  const Eigen::Index d = data[0].size();
  FeatureScaling s;
  s.lo = Eigen::VectorXd::Constant(d, std::numeric_limits<double>::infinity());
  s.hi = Eigen::VectorXd::Constant(d, -std::numeric_limits<double>::infinity());
  for (const AcapFeatures& x : data) {
    if (x.size() != d) throw InvalidArgument("FeatureScaling::fit: poses differ in #V");
    const Eigen::Map<const Eigen::VectorXd> v(x.data(), d);
    s.lo = s.lo.cwiseMin(v);
    s.hi = s.hi.cwiseMax(v);
  }
  return s;
}

Eigen::VectorXf FeatureScaling::scale(const AcapFeatures& x) const {
  if (x.size() != lo.size())
    throw InvalidArgument("FeatureScaling::scale: features have " + std::to_string(x.size()) +
                          " values, expected " + std::to_string(lo.size()));
  const Eigen::Map<const Eigen::VectorXd> v(x.data(), x.size());
  Eigen::VectorXf y(v.size());
  for (Eigen::Index k = 0; k < v.size(); ++k) {
    const double w = hi[k] - lo[k];
    y[k] = w > kConstantWidth
               ? float(std::clamp(1.9 * (v[k] - lo[k]) / w - 0.95, -kScaledLimit, kScaledLimit))
               : 0.0f;
  }
  return y;
}

AcapFeatures FeatureScaling::unscale(const Eigen::Ref<const Eigen::VectorXf>& y) const {
  if (y.size() != lo.size())
    throw InvalidArgument("FeatureScaling::unscale: got " + std::to_string(y.size()) +
                          " values, expected " + std::to_string(lo.size()));
  AcapFeatures x(lo.size() / 9, 9);
  Eigen::Map<Eigen::VectorXd> v(x.data(), x.size());
  for (Eigen::Index k = 0; k < v.size(); ++k) {
    const double w = hi[k] - lo[k];
    v[k] = w > kConstantWidth ? lo[k] + (double(y[k]) + 0.95) * w / 1.9 : lo[k];
  }
  return x;
}

}  // namespace lcol
