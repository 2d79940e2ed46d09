#include "acap/deformation.h"

#include <Eigen/Dense>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "mesh/adjacency.h"
#include "mesh/errors.h"

namespace lcol {


struct DeformationModel::Impl {
  Faces F;
  Vertices ref;
  Vec3 ref_centroid;
  int nv = 0;
  DeformationOptions options;
  // 1-ring CSR and, per directed ring edge (i, j), the coefficient vector
  // c_ij = w_ij M_i (q_i - q_j), so that T_i(p) = sum_j (p_i - p_j) c_ij^T + lambda_i M_i.
  std::vector<int> offsets, nbrs;
  std::vector<Eigen::Vector3d> coef;
  std::vector<Eigen::Matrix3d> bias;  // lambda_i M_i
  // Reconstruction: G (3#V x #V-1, vertex 0 pinned) maps one coordinate of p to the
  // matching rows of all T_i; K = G^T G is factored.
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  Eigen::SparseMatrix<double> K;  // normal matrix (for refinement)
  // The factor P K P^T = L D L^T unpacked for a solve of the x, y, z columns in one pass.
  std::vector<int> l_start, l_row;
  std::vector<double> l_val, d_inv;
  std::vector<int> perm;  // row i of b goes to row perm[i]
  using Block = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
  void solve3(Block& x) const;
  double factor_s = 0;
  int links = 0;  // links added between components (component_links)
};

namespace {

// Cotangent weights of the undirected edges, per directed ring edge in CSR order.
std::vector<double> cotangent_weights(const Faces& F, const Vertices& q, const std::vector<int>& off,
                                      const std::vector<int>& nb) {
  std::vector<double> w(nb.size(), 0.0);
  auto slot = [&](int i, int j) {
    const auto b = nb.begin() + off[i], e = nb.begin() + off[i + 1];
    return int(std::lower_bound(b, e, j) - nb.begin());
  };
  for (int f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int o = F(f, k), i = F(f, (k + 1) % 3), j = F(f, (k + 2) % 3);
      const Vec3 a = q.row(i) - q.row(o), b = q.row(j) - q.row(o);
      const double s = a.cross(b).norm();
      if (!(s > 0)) continue;
      const double cot = a.dot(b) / s;
      w[slot(i, j)] += 0.5 * cot;
      w[slot(j, i)] += 0.5 * cot;
    }
  return w;
}

// A mesh of several connected components (eyes, teeth, garments) leaves the translation of
// every component but vertex 0's undetermined by the gradients. Each other component is
// joined to the largest one by links: its vertex a closest to the largest component, to that
// component's closest vertex b and to b's 1-ring (so a link exists even where a and b
// coincide, as along a seam split into two components). Returns the undirected links (a, x).
std::vector<std::pair<int, int>> component_links(const Vertices& q, const std::vector<int>& off,
                                                 const std::vector<int>& nb) {
  const int nv = int(q.rows());
  std::vector<int> comp(nv, -1), size;
  std::vector<int> stack;
  for (int s = 0; s < nv; ++s) {
    if (comp[s] >= 0) continue;
    const int c = int(size.size());
    size.push_back(0);
    comp[s] = c;
    stack.assign(1, s);
    while (!stack.empty()) {
      const int i = stack.back();
      stack.pop_back();
      ++size[c];
      for (int t = off[i]; t < off[i + 1]; ++t)
        if (comp[nb[t]] < 0) comp[nb[t]] = c, stack.push_back(nb[t]);
    }
  }
  std::vector<std::pair<int, int>> links;
  if (size.size() < 2) return links;
  const int big = int(std::max_element(size.begin(), size.end()) - size.begin());
  // The largest component's vertices sorted along the axis of largest extent: a nearest
  // query scans outwards from the query's position on that axis and stops once the axis gap
  // alone exceeds the best distance (exact, and fast unless the body is one thin slab).
  int ax = 0;
  {
    const Eigen::RowVector3d ext = q.colwise().maxCoeff() - q.colwise().minCoeff();
    ext.maxCoeff(&ax);
  }
  std::vector<int> in_big;
  for (int i = 0; i < nv; ++i)
    if (comp[i] == big) in_big.push_back(i);
  std::sort(in_big.begin(), in_big.end(), [&](int u, int v) {
    return q(u, ax) < q(v, ax) || (q(u, ax) == q(v, ax) && u < v);
  });
  std::vector<double> key(in_big.size());
  for (size_t k = 0; k < in_big.size(); ++k) key[k] = q(in_big[k], ax);
  auto nearest_in_big = [&](int v, double& best_d2) {
    const double x = q(v, ax);
    const size_t mid = size_t(std::lower_bound(key.begin(), key.end(), x) - key.begin());
    int best = -1;
    best_d2 = std::numeric_limits<double>::infinity();
    auto visit = [&](size_t k) {
      const double d2 = (q.row(v) - q.row(in_big[k])).squaredNorm();
      if (d2 < best_d2 || (d2 == best_d2 && in_big[k] < best)) best_d2 = d2, best = in_big[k];
    };
    size_t lo = mid, hi = mid;  // [lo, hi) visited
    while (lo > 0 || hi < key.size()) {
      const double gap_lo = lo > 0 ? x - key[lo - 1] : std::numeric_limits<double>::infinity();
      const double gap_hi = hi < key.size() ? key[hi] - x : std::numeric_limits<double>::infinity();
      const double gap = std::min(gap_lo, gap_hi);
      if (gap * gap > best_d2) break;
      if (gap_lo <= gap_hi) visit(--lo);
      else visit(hi++);
    }
    return best;
  };
  std::vector<std::vector<int>> members(size.size());
  for (int i = 0; i < nv; ++i)
    if (comp[i] != big) members[comp[i]].push_back(i);
  for (const std::vector<int>& m : members) {
    if (m.empty()) continue;
    // Up to 4096 candidates a of the component (evenly spaced), the nearest vertex b of the
    // largest component to each; the closest pair found is refined by one pass each way.
    const size_t stride = (m.size() + 4095) / 4096;
    int a = m[0], b = -1;
    double bd = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < m.size(); k += stride) {
      double d2;
      const int x = nearest_in_big(m[k], d2);
      if (d2 < bd) bd = d2, a = m[k], b = x;
    }
    {
      double best = std::numeric_limits<double>::infinity();
      for (int x : m) {
        const double d2 = (q.row(b) - q.row(x)).squaredNorm();
        if (d2 < best) best = d2, a = x;
      }
    }
    double d2;
    b = nearest_in_big(a, d2);
    links.emplace_back(a, b);
    for (int t = off[b]; t < off[b + 1]; ++t) links.emplace_back(a, nb[t]);
  }
  return links;
}

// The ring CSR with the links added both ways (lists stay sorted, no duplicates); `is_link`
// marks the added slots.
void add_links(std::vector<int>& off, std::vector<int>& nb, std::vector<char>& is_link,
               const std::vector<std::pair<int, int>>& links) {
  const int nv = int(off.size()) - 1;
  std::vector<std::vector<int>> extra(nv);
  for (const auto& [a, x] : links) extra[a].push_back(x), extra[x].push_back(a);
  std::vector<int> noff(1, 0), nnb;
  is_link.clear();
  for (int i = 0; i < nv; ++i) {
    std::vector<int> ring(nb.begin() + off[i], nb.begin() + off[i + 1]);
    std::vector<char> link(ring.size(), 0);
    std::sort(extra[i].begin(), extra[i].end());
    extra[i].erase(std::unique(extra[i].begin(), extra[i].end()), extra[i].end());
    for (int x : extra[i]) ring.push_back(x), link.push_back(1);
    std::vector<int> order(ring.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = int(k);
    std::sort(order.begin(), order.end(), [&](int u, int v) { return ring[u] < ring[v]; });
    for (int k : order) nnb.push_back(ring[k]), is_link.push_back(link[k]);
    noff.push_back(int(nnb.size()));
  }
  off.swap(noff);
  nb.swap(nnb);
}

}  // namespace

DeformationModel::DeformationModel(const Faces& F, const Vertices& reference,
                                   DeformationOptions options)
    : impl_(std::make_unique<Impl>()) {
  const auto t0 = std::chrono::steady_clock::now();
  validate_mesh(reference, F, "DeformationModel reference");
  Impl& m = *impl_;
  m.F = F;
  m.ref = reference;
  m.nv = int(reference.rows());
  m.options = options;
  m.ref_centroid = reference.colwise().mean().transpose();
  const VertexAdjacency adj = vertex_vertex_adjacency(F, m.nv);
  m.offsets = adj.offsets;
  m.nbrs = adj.vertices;
  for (int i = 0; i < m.nv; ++i)
    if (m.offsets[i + 1] == m.offsets[i])
      throw InvalidArgument("DeformationModel reference: vertex " + std::to_string(i) + " (from 0)" +
                            " is in no triangle");
  const std::vector<std::pair<int, int>> links = component_links(reference, m.offsets, m.nbrs);
  double mean_edge = 0;  // of the mesh's own ring edges (the links' weight scale)
  std::vector<char> is_link(m.nbrs.size(), 0);
  if (!links.empty()) {
    for (int i = 0; i < m.nv; ++i)
      for (int s = m.offsets[i]; s < m.offsets[i + 1]; ++s)
        mean_edge += (reference.row(i) - reference.row(m.nbrs[s])).norm();
    mean_edge /= double(m.nbrs.size());
    add_links(m.offsets, m.nbrs, is_link, links);
  }
  m.links = int(links.size());
  std::vector<double> w = cotangent_weights(F, reference, m.offsets, m.nbrs);
  double mean = 0;
  for (size_t s = 0; s < w.size(); ++s)
    if (!is_link[s]) mean += std::fabs(w[s]);
  mean /= std::max<size_t>(1, w.size() - size_t(std::count(is_link.begin(), is_link.end(), 1)));
  if (!(mean > 0))
    throw InvalidArgument("DeformationModel reference: every triangle has zero area");
  for (double& x : w) x = std::max(x, options.min_weight_ratio * mean);
  // A link weighs like a ring edge of the mean length: w = mean (h / d)^2 for a link of
  // length d > h, so that a long link does not dominate its vertex's fit.
  for (int i = 0; i < m.nv && !links.empty(); ++i)
    for (int s = m.offsets[i]; s < m.offsets[i + 1]; ++s)
      if (is_link[s]) {
        const double d = (reference.row(i) - reference.row(m.nbrs[s])).norm();
        w[s] = d > mean_edge ? mean * (mean_edge / d) * (mean_edge / d) : mean;
      }

  m.coef.resize(m.nbrs.size());
  m.bias.resize(m.nv);
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(m.nbrs.size() * 6);
  for (int i = 0; i < m.nv; ++i) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    for (int s = m.offsets[i]; s < m.offsets[i + 1]; ++s) {
      const Vec3 e = reference.row(i) - reference.row(m.nbrs[s]);
      A += w[s] * e * e.transpose();
    }
    // A zero-area triangle adds no cotangent weight (its edges keep the clamped minimum), so
    // only a 1-ring with no extent at all leaves T_i undefined.
    if (!(A.trace() > 0))
      throw InvalidArgument("DeformationModel reference: vertex " + std::to_string(i) + " (from 0)" +
                            " coincides with every vertex of its 1-ring");
    const double lambda = 1e-12 * A.trace();
    const Eigen::Matrix3d M = (A + lambda * Eigen::Matrix3d::Identity()).inverse();
    m.bias[i] = lambda * M;
    for (int s = m.offsets[i]; s < m.offsets[i + 1]; ++s) {
      const int j = m.nbrs[s];
      const Vec3 e = reference.row(i) - reference.row(j);
      const Eigen::Vector3d c = w[s] * (M * e);
      m.coef[s] = c;
      // Row 3i+c of G: coefficient of p_i is +c, of p_j is -c.
      for (int r = 0; r < 3; ++r) {
        if (i != 0) trip.emplace_back(3 * i + r, i - 1, c[r]);
        if (j != 0) trip.emplace_back(3 * i + r, j - 1, -c[r]);
      }
    }
  }
  // Vertex 0 is pinned at the origin (its column removed); the centroid is set afterwards.
  Eigen::SparseMatrix<double> G(3 * m.nv, m.nv - 1);
  G.setFromTriplets(trip.begin(), trip.end());
  m.K = Eigen::SparseMatrix<double>(G.transpose()) * G;
  m.solver.compute(m.K);
  if (m.solver.info() != Eigen::Success)
    throw InvalidArgument("DeformationModel: the reconstruction system is singular (is the "
                          "mesh connected?)");
  {
    const auto& L = m.solver.matrixL().nestedExpression();
    const int n = int(L.cols());
    m.l_start.assign(1, 0);
    for (int j = 0; j < n; ++j) {
      for (Eigen::SparseMatrix<double>::InnerIterator it(L, j); it; ++it)
        if (it.row() > j) m.l_row.push_back(int(it.row())), m.l_val.push_back(it.value());
      m.l_start.push_back(int(m.l_row.size()));
    }
    // A pivot at rounding level means a singular system that LDLT did not flag (the
    // pivots of a positive definite K are at least its smallest eigenvalue).
    const double scale = m.K.diagonal().cwiseAbs().maxCoeff();
    auto num = [](double x) {
      std::ostringstream o;
      o << x;
      return o.str();
    };
    m.d_inv.resize(n);
    for (int j = 0; j < n; ++j) {
      const double d = m.solver.vectorD()[j];
      if (!(d > 1e-12 * scale))
        throw InvalidArgument("DeformationModel: the reconstruction system is singular (pivot " +
                              std::to_string(j) + " of " + std::to_string(n) + " is " +
                              num(d) + ", the largest diagonal " +
                              num(scale) + ")");
      m.d_inv[j] = 1.0 / d;
    }
    m.perm.resize(n);
    for (int i = 0; i < n; ++i) m.perm[i] = m.solver.permutationP().indices()[i];
  }
  m.factor_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

DeformationModel::~DeformationModel() = default;
DeformationModel::DeformationModel(DeformationModel&&) noexcept = default;
DeformationModel& DeformationModel::operator=(DeformationModel&&) noexcept = default;

int DeformationModel::num_vertices() const { return impl_->nv; }
int DeformationModel::num_links() const { return impl_->links; }
const Faces& DeformationModel::faces() const { return impl_->F; }
const Vertices& DeformationModel::reference() const { return impl_->ref; }
const std::vector<int>& DeformationModel::ring_offsets() const { return impl_->offsets; }
const std::vector<int>& DeformationModel::ring_neighbours() const { return impl_->nbrs; }
double DeformationModel::factor_seconds() const { return impl_->factor_s; }

Gradients DeformationModel::gradients(const Vertices& V) const {
  const Impl& m = *impl_;
  if (V.rows() != m.nv)
    throw TopologyError("DeformationModel::gradients: pose has " + std::to_string(V.rows()) +
                        " vertices, expected " + std::to_string(m.nv));
  Gradients T(m.nv, 9);
  for (int i = 0; i < m.nv; ++i) {
    Eigen::Matrix3d Ti = m.bias[i];
    for (int s = m.offsets[i]; s < m.offsets[i + 1]; ++s) {
      const Vec3 d = V.row(i) - V.row(m.nbrs[s]);
      Ti.noalias() += d * m.coef[s].transpose();
    }
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) T(i, 3 * r + c) = Ti(r, c);
  }
  return T;
}

// x <- K^{-1} x for the three columns together (one pass over the factor, not three).
void DeformationModel::Impl::solve3(Block& x) const {
  const int n = int(perm.size());
  Block y(n, 3);
  for (int i = 0; i < n; ++i) y.row(perm[i]) = x.row(i);
  for (int j = 0; j < n; ++j) {
    const Eigen::RowVector3d yj = y.row(j);
    for (int k = l_start[j]; k < l_start[j + 1]; ++k) y.row(l_row[k]) -= l_val[k] * yj;
  }
  for (int j = 0; j < n; ++j) y.row(j) *= d_inv[j];
  for (int j = n - 1; j >= 0; --j) {
    Eigen::RowVector3d acc = y.row(j);
    for (int k = l_start[j]; k < l_start[j + 1]; ++k) acc -= l_val[k] * y.row(l_row[k]);
    y.row(j) = acc;
  }
  for (int i = 0; i < n; ++i) x.row(i) = y.row(perm[i]);
}

Vertices DeformationModel::reconstruct(const Gradients& T) const {
  return reconstruct(T, impl_->ref_centroid);
}

Vertices DeformationModel::reconstruct(const Gradients& T, const Vec3& centroid) const {
  const Impl& m = *impl_;
  if (T.rows() != m.nv)
    throw InvalidArgument("DeformationModel::reconstruct: gradients have " +
                          std::to_string(T.rows()) + " rows, expected " + std::to_string(m.nv));
  // Right-hand side G^T b, assembled per ring edge: row block i of G holds +c_ij at column
  // i and -c_ij at column j, and b_i = T_i - bias_i, so (T_i - bias_i) c_ij goes to i and j.
  Impl::Block rhs = Impl::Block::Zero(m.nv, 3);
  for (int i = 0; i < m.nv; ++i) {
    Eigen::Matrix3d Ti;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) Ti(r, c) = T(i, 3 * r + c) - m.bias[i](r, c);
    for (int s = m.offsets[i]; s < m.offsets[i + 1]; ++s) {
      const Eigen::Vector3d g = Ti * m.coef[s];
      rhs.row(i) += g.transpose();
      rhs.row(m.nbrs[s]) -= g.transpose();
    }
  }
  // Vertex 0 is pinned: drop its row.
  const Impl::Block b = rhs.bottomRows(m.nv - 1);
  Impl::Block x = b;
  m.solve3(x);
  for (int s = 0; s < m.options.refinement_steps; ++s) {
    Impl::Block r = b - m.K * x;
    m.solve3(r);
    x += r;
  }
  Vertices P(m.nv, 3);
  P.row(0).setZero();
  for (int i = 1; i < m.nv; ++i) P.row(i) = x.row(i - 1);
  const Eigen::RowVector3d shift = centroid.transpose() - P.colwise().mean();
  P.rowwise() += shift;
  return P;
}

DeformationModel reference_model(const MeshFamily& family, int ref, DeformationOptions options) {
  if (ref < 0 || size_t(ref) >= family.poses.size())
    throw InvalidArgument("reference pose " + std::to_string(ref) + " of a family of " +
                          std::to_string(family.poses.size()));
  try {
    return DeformationModel(family.F, family.poses[size_t(ref)], options);
  } catch (const InvalidArgument& e) {
    const std::string file = size_t(ref) < family.files.size() ? family.files[size_t(ref)] : "";
    throw InvalidArgument(file + ": " + e.what() +
                          " (choose another pose with --reference, or repair the mesh)");
  }
}

}  // namespace lcol
