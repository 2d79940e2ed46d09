// Bilevel mesh autoencoder (libtorch). See embedding.h for the model.
#include "nn/embedding.h"

#include <ATen/CPUGeneratorImpl.h>
#include <Eigen/SparseCore>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <queue>
#include <sstream>

#include "mesh/adjacency.h"
#include "mesh/errors.h"
#include "mesh/hash.h"
#include "nn/torch_util.h"

namespace lcol {

namespace {

using nn_detail::atomic_save;
using nn_detail::set_torch_threads;
using nn_detail::to_eigen;
using nn_detail::to_tensor;

constexpr int64_t kFormat = 1;

// Row-normalised adjacency (mean over the 1-ring) as Eigen CSR [V, V], and its transpose.
struct MeanOperator {
  Eigen::SparseMatrix<float, Eigen::RowMajor> A, At;
};

std::shared_ptr<MeanOperator> mean_operator(const torch::Tensor& rows, const torch::Tensor& cols,
                                            int nv) {
  auto op = std::make_shared<MeanOperator>();
  std::vector<Eigen::Triplet<float>> t;
  std::vector<int> deg(nv, 0);
  const auto R = rows.accessor<int64_t, 1>(), C = cols.accessor<int64_t, 1>();
  for (int64_t k = 0; k < rows.size(0); ++k) ++deg[R[k]];
  for (int64_t k = 0; k < rows.size(0); ++k)
    t.emplace_back(int(R[k]), int(C[k]), 1.0f / float(deg[R[k]]));
  op->A.resize(nv, nv);
  op->A.setFromTriplets(t.begin(), t.end());
  op->At = op->A.transpose();
  return op;
}

// The 1-ring graph as (row, col) index tensors, stored with the model.
std::pair<torch::Tensor, torch::Tensor> ring_graph(const Faces& F, int nv) {
  const VertexAdjacency adj = vertex_vertex_adjacency(F, nv);
  const int64_t nnz = int64_t(adj.vertices.size());
  torch::Tensor r = torch::empty({nnz}, torch::kInt64), c = torch::empty({nnz}, torch::kInt64);
  auto R = r.accessor<int64_t, 1>(), C = c.accessor<int64_t, 1>();
  for (int i = 0; i < nv; ++i)
    for (int s = adj.offsets[i]; s < adj.offsets[i + 1]; ++s) R[s] = i, C[s] = adj.vertices[s];
  return {r, c};
}

using RowMajorMap = Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>;

// y = A x for x [V, n] (autograd: grad_x = A^T grad_y), with Eigen's sparse product.
struct NeighbourMean : torch::autograd::Function<NeighbourMean> {
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor x,
                               int64_t op_handle) {
    const auto* op = reinterpret_cast<const MeanOperator*>(op_handle);
    ctx->saved_data["op"] = op_handle;
    x = x.contiguous();
    torch::Tensor y = torch::empty_like(x);
    RowMajorMap(y.data_ptr<float>(), y.size(0), y.size(1)).noalias() =
        op->A * RowMajorMap(x.data_ptr<float>(), x.size(0), x.size(1));
    return y;
  }
  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list g) {
    const auto* op = reinterpret_cast<const MeanOperator*>(ctx->saved_data["op"].toInt());
    torch::Tensor gy = g[0].contiguous();
    torch::Tensor gx = torch::empty_like(gy);
    RowMajorMap(gx.data_ptr<float>(), gx.size(0), gx.size(1)).noalias() =
        op->At * RowMajorMap(gy.data_ptr<float>(), gy.size(0), gy.size(1));
    return {gx, torch::Tensor()};
  }
};

// Mean over the 1-ring of x [B, V, 9] -> [B, V, 9].
torch::Tensor ring_mean(const MeanOperator& op, const torch::Tensor& x) {
  const int64_t B = x.size(0), V = x.size(1);
  torch::Tensor xp = x.permute({1, 0, 2}).reshape({V, B * 9});
  torch::Tensor y = NeighbourMean::apply(xp, reinterpret_cast<int64_t>(&op));
  return y.view({V, B, 9}).permute({1, 0, 2});
}

// Graph distances along mesh edges (Dijkstra) from `source`, on the reference pose.
std::vector<double> geodesic_from(const VertexAdjacency& adj, const Vertices& ref, int source) {
  const int nv = int(ref.rows());
  std::vector<double> d(nv, INFINITY);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> q;
  d[source] = 0;
  q.push({0.0, source});
  while (!q.empty()) {
    const auto [du, u] = q.top();
    q.pop();
    if (du > d[u]) continue;
    for (int s = adj.offsets[u]; s < adj.offsets[u + 1]; ++s) {
      const int v = adj.vertices[s];
      const double dv = du + (ref.row(u) - ref.row(v)).norm();
      if (dv < d[v]) d[v] = dv, q.push({dv, v});
    }
  }
  return d;
}

}  // namespace

struct BilevelEmbedding::Impl : torch::nn::Module {
  int V = 0, K = 0, D = 0;
  EmbeddingOptions options;
  torch::Tensor ring_rows, ring_cols;  // the 1-ring graph (saved with the model)
  std::shared_ptr<MeanOperator> op;
  // Level 1.
  torch::Tensor mean;  // [9V] training mean (a buffer, not trained)
  torch::Tensor Ws_e, Wn_e, b_e, C, Ws_d, Wn_d, b_d;
  // Level 2: K linear autoencoders (encoder convolutions per k, decoder convolution shared).
  torch::Tensor Ws2_e, Wn2_e, C2, Ws2_d, Wn2_d, b2_d;

  void init(int nv, int k, int d, const EmbeddingOptions& o) {
    V = nv, K = k, D = d, options = o;
    const int64_t n9 = 9 * int64_t(V);
    auto eye = torch::eye(9);
    auto small = [&](std::vector<int64_t> s, double std) { return torch::randn(s) * std; };
    mean = register_buffer("mean", torch::zeros({n9}));
    Ws_e = register_parameter("Ws_e", eye.clone() + small({9, 9}, 0.05));
    Wn_e = register_parameter("Wn_e", small({9, 9}, 0.05));
    b_e = register_parameter("b_e", torch::zeros({9}));
    C = register_parameter("C", small({K, n9}, 1.0 / std::sqrt(double(n9))));
    Ws_d = register_parameter("Ws_d", eye.clone() + small({9, 9}, 0.05));
    Wn_d = register_parameter("Wn_d", small({9, 9}, 0.05));
    b_d = register_parameter("b_d", torch::zeros({9}));
    Ws2_e = register_parameter("Ws2_e", eye.repeat({K, 1, 1}) + small({K, 9, 9}, 0.05));
    Wn2_e = register_parameter("Wn2_e", small({K, 9, 9}, 0.05));
    C2 = register_parameter("C2", small({K, D, n9}, 1.0 / std::sqrt(double(n9))));
    Ws2_d = register_parameter("Ws2_d", eye.clone() + small({9, 9}, 0.05));
    Wn2_d = register_parameter("Wn2_d", small({9, 9}, 0.05));
    b2_d = register_parameter("b2_d", torch::zeros({9}));
  }
  void set_graph(torch::Tensor rows, torch::Tensor cols) {
    ring_rows = rows, ring_cols = cols;
    op = mean_operator(rows, cols, V);
  }

  // Graph convolution on x [B, V, 9]: x Ws + mean_ring(x) Wn + b.
  torch::Tensor conv(const torch::Tensor& x, const torch::Tensor& Ws, const torch::Tensor& Wn,
                     const torch::Tensor& b) const {
    return torch::matmul(x, Ws) + torch::matmul(ring_mean(*op, x), Wn) + b;
  }
  torch::Tensor mask() const {  // [K, V]
    torch::Tensor e = C.detach().view({K, V, 9}).pow(2).sum(-1);
    return e / e.sum(0, true).clamp_min(1e-30);
  }
  // Level 1 works on the deviation from the training mean (a per-dimension offset the
  // tied weights would otherwise have to spend latent capacity on).
  torch::Tensor enc1(const torch::Tensor& x) const {  // [B, 9V] -> [B, K]
    torch::Tensor h = torch::tanh(conv((x - mean).view({-1, V, 9}), Ws_e, Wn_e, b_e));
    return torch::mm(h.reshape({-1, 9 * int64_t(V)}), C.t());
  }
  torch::Tensor dec1(const torch::Tensor& z) const {  // [B, K] -> [B, 9V]
    torch::Tensor y = torch::mm(z, C).view({-1, V, 9});
    return mean + conv(y, Ws_d, Wn_d, b_d).reshape({-1, 9 * int64_t(V)});
  }
  // Level 2. Autoencoder k sees the masked residual M[k] * r through a linear graph
  // convolution (own Ws, Wn) and a fully connected layer C2[k] (D x 9V, tied with its
  // decoder). Because both are linear and the mask is diagonal, the K encoders collapse into
  // one product with effective weights, and the masked sum of the K decoders into one
  // product with E = M * C2, so the cost does not grow with K times the batch.
  // (mean_ring(M[k] * r) is taken as M[k] * mean_ring(r): the masks vary slowly.)
  torch::Tensor masked_C2() const {  // E [K, D, V, 9] = M[k, v] C2[k, d, v, :]
    return C2.view({K, D, V, 9}) * mask().view({K, 1, V, 1});
  }
  torch::Tensor enc2(const torch::Tensor& r) const {  // [B, 9V] -> Zk [B, K*D]
    const int64_t B = r.size(0);
    const torch::Tensor x = r.view({B, V, 9});
    const torch::Tensor xn = ring_mean(*op, x).reshape({B, 9 * int64_t(V)});
    const torch::Tensor E = masked_C2();
    // z[k,d] = sum_v (x_v Ws_k) . E[k,d,v,:] = sum_v x_v . (E[k,d,v,:] Ws_k^T)
    const torch::Tensor W1 = torch::matmul(E, Ws2_e.transpose(1, 2).unsqueeze(1)).reshape({K * D, -1});
    const torch::Tensor W2 = torch::matmul(E, Wn2_e.transpose(1, 2).unsqueeze(1)).reshape({K * D, -1});
    return torch::mm(r.reshape({B, -1}), W1.t()) + torch::mm(xn, W2.t());
  }
  // Zk [B, K*D] -> correction [B, 9V]: sum_k M[k] * (C2[k]^T z_k), then one linear graph
  // convolution.
  torch::Tensor dec2(const torch::Tensor& zk) const {
    const int64_t B = zk.size(0);
    const torch::Tensor sum = torch::mm(zk, masked_C2().reshape({K * D, -1})).view({B, V, 9});
    return conv(sum, Ws2_d, Wn2_d, b2_d).reshape({B, 9 * int64_t(V)});
  }
  torch::Tensor encode(const torch::Tensor& x) const {
    torch::Tensor z0 = enc1(x);
    return torch::cat({z0, enc2(x - dec1(z0))}, 1);
  }
  torch::Tensor decode(const torch::Tensor& z) const {
    return dec1(z.narrow(1, 0, K)) + dec2(z.narrow(1, K, K * D));
  }

  std::vector<torch::Tensor> level_params(int level) {
    if (level == 1) return {Ws_e, Wn_e, b_e, C, Ws_d, Wn_d, b_d};
    return {Ws2_e, Wn2_e, C2, Ws2_d, Wn2_d, b2_d};
  }
  void write(torch::serialize::OutputArchive& ar) const {
    ar.write("meta", torch::tensor({kFormat, int64_t(V), int64_t(K), int64_t(D)}, torch::kInt64));
    ar.write("ring_rows", ring_rows);
    ar.write("ring_cols", ring_cols);
    for (const auto& p : named_parameters()) ar.write(p.key(), p.value());
    for (const auto& b : named_buffers()) ar.write(b.key(), b.value());
  }
  void read(torch::serialize::InputArchive& ar) {
    torch::NoGradGuard ng;
    for (auto& p : named_parameters()) {
      torch::Tensor t;
      ar.read(p.key(), t);
      if (!t.sizes().equals(p.value().sizes()))
        throw Error("parameter " + p.key() + " has the wrong shape");
      p.value().copy_(t);
    }
    for (auto& b : named_buffers()) {
      torch::Tensor t;
      ar.read(b.key(), t);
      if (!t.sizes().equals(b.value().sizes()))
        throw Error("buffer " + b.key() + " has the wrong shape");
      b.value().copy_(t);
    }
    torch::Tensor r, c;
    ar.read("ring_rows", r);
    ar.read("ring_cols", c);
    if (r.numel() != c.numel() || (r.numel() && (r.max().item<int64_t>() >= V || c.max().item<int64_t>() >= V)))
      throw Error("damaged ring graph");
    set_graph(r, c);
  }
};

BilevelEmbedding::BilevelEmbedding() = default;
BilevelEmbedding::~BilevelEmbedding() = default;
BilevelEmbedding::BilevelEmbedding(BilevelEmbedding&&) noexcept = default;
BilevelEmbedding& BilevelEmbedding::operator=(BilevelEmbedding&&) noexcept = default;

namespace {

// Locality weights Lambda [K, V] from the current C (Tan et al. 2018).
torch::Tensor locality_weights(const torch::Tensor& C, int K, int V, const VertexAdjacency& adj,
                               const Vertices& ref, double dmin, double dmax) {
  torch::Tensor norms = C.detach().view({K, V, 9}).pow(2).sum(-1);
  torch::Tensor lambda = torch::empty({K, V});
  auto L = lambda.accessor<float, 2>();
  for (int k = 0; k < K; ++k) {
    const int centre = int(norms[k].argmax().item<int64_t>());
    const std::vector<double> d = geodesic_from(adj, ref, centre);
    double dm = 0;
    for (double x : d)
      if (std::isfinite(x)) dm = std::max(dm, x);
    for (int i = 0; i < V; ++i) {
      const double t = std::isfinite(d[i]) && dm > 0 ? d[i] / dm : 1.0;
      L[k][i] = float(std::clamp((t - dmin) / (dmax - dmin), 0.0, 1.0));
    }
  }
  return lambda;
}

}  // namespace

BilevelEmbedding BilevelEmbedding::train(const MatrixXfR& Xe, const Faces& F,
                                         const Vertices& reference, const EmbeddingOptions& o,
                                         const std::string& checkpoint,
                                         const std::function<void(const TrainProgress&)>& progress) {
  const int nv = int(reference.rows());
  if (Xe.cols() != 9 * int64_t(nv))
    throw InvalidArgument("train-embedding: features have " + std::to_string(Xe.cols()) +
                          " columns, expected 9 x " + std::to_string(nv));
  if (Xe.rows() < 2) throw InvalidArgument("train-embedding: need at least 2 poses");
  if (o.z0 < 1 || o.z2 < 1 || o.batch < 1)
    throw InvalidArgument("train-embedding: z0, z2 and batch must be positive");
  // A domain is a soft set of vertices: more domains than vertices is no decomposition (and
  // a latent size that grows without bound: --z0 4096 on 600 vertices took 5.9 GB).
  if (o.z0 > nv)
    throw InvalidArgument("train-embedding: --z0 " + std::to_string(o.z0) + " domains for a mesh of " +
                          std::to_string(nv) + " vertices (at most one domain per vertex)");
  auto bad = [](const std::string& name, double v, const std::string& want) {
    std::ostringstream m;
    m << "train-embedding: " << name << " must be " << want << ", got " << v;
    return InvalidArgument(m.str());
  };
  if (!(std::isfinite(o.lr) && o.lr > 0)) throw bad("lr", o.lr, "finite and > 0");
  if (!(std::isfinite(o.sparsity) && o.sparsity >= 0)) throw bad("sparsity", o.sparsity, "finite and >= 0");
  if (!(std::isfinite(o.dmin) && std::isfinite(o.dmax) && 0 <= o.dmin && o.dmin <= o.dmax))
    throw bad("dmin", o.dmin, "finite with 0 <= dmin <= dmax");
  if (o.epochs1 < 0) throw bad("epochs1", o.epochs1, ">= 0");
  if (o.epochs2 < 0) throw bad("epochs2", o.epochs2, ">= 0");
  set_torch_threads(o.threads);
  torch::manual_seed(o.seed);
  BilevelEmbedding emb;
  emb.impl_ = std::make_unique<Impl>();
  Impl& m = *emb.impl_;
  m.init(nv, o.z0, o.z2, o);
  {
    auto [rows, cols] = ring_graph(F, nv);
    m.set_graph(rows, cols);
  }
  const VertexAdjacency adj = vertex_vertex_adjacency(F, nv);
  const torch::Tensor X = to_tensor(Xe);
  const int64_t N = X.size(0);
  m.mean.copy_(X.mean(0));
  const torch::Tensor meta = torch::tensor(
      {kFormat, N, int64_t(nv), int64_t(o.z0), int64_t(o.z2), int64_t(o.epochs1),
       int64_t(o.epochs2), int64_t(o.batch), int64_t(o.seed)},
      torch::kInt64);

  // What the meta leaves out: the real-valued options and the data itself (FNV-1a over the
  // features and the reference). Checkpoints written before this key have none and are
  // resumed as before.
  torch::Tensor key;
  {
    Fnv1a64 h;
    h.add(Xe.data(), size_t(Xe.size()) * sizeof(float));
    h.add(reference.data(), size_t(reference.size()) * sizeof(double));
    const double reals[4] = {o.lr, o.sparsity, o.dmin, o.dmax};
    h.add(reals, sizeof(reals));
    key = torch::tensor({int64_t(h.h)}, torch::kInt64);
  }
  int start_level = 1, start_epoch = 0;
  // The last epoch's mean loss per level (index 1, 2), kept in checkpoints so that a resumed
  // run reports a finished level's figure too.
  double last_loss[3] = {0, 0, 0};
  torch::Tensor lambda;  // level-1 locality weights (part of the training state)
  torch::optim::Adam opt1(m.level_params(1), torch::optim::AdamOptions(o.lr));
  torch::optim::Adam opt2(m.level_params(2), torch::optim::AdamOptions(o.lr));
  if (!checkpoint.empty() && std::filesystem::exists(checkpoint)) {
    torch::serialize::InputArchive ar;
    nn_detail::load_archive(ar, checkpoint, "a training checkpoint");
    torch::Tensor saved_meta, where;
    // A readable archive of another kind (a model's embedding.pt copied here): no train_meta.
    if (!ar.try_read("train_meta", saved_meta))
      throw Error(checkpoint + ": not a training checkpoint (a readable archive without its train_meta); remove it to restart");
    torch::Tensor saved_key;
    if (!saved_meta.equal(meta) || (ar.try_read("train_key", saved_key) && !saved_key.equal(key)))
      throw CheckpointMismatch(checkpoint);
    try {
      ar.read("where", where);
      start_level = int(where[0].item<int64_t>());
      start_epoch = int(where[1].item<int64_t>());
      m.read(ar);
      torch::serialize::InputArchive a1, a2;
      ar.read("opt1", a1);
      ar.read("opt2", a2);
      opt1.load(a1);
      opt2.load(a2);
      if (start_level == 1) ar.read("lambda", lambda);
    } catch (const c10::Error& e) {
      throw Error(checkpoint + ": not a complete training checkpoint (" + e.what_without_backtrace() +
                  "); remove it to restart");
    }
    torch::Tensor losses;
    if (ar.try_read("last_loss", losses) && losses.numel() == 3) {
      for (int l = 1; l <= 2; ++l) last_loss[l] = losses[l].item<double>();
      // Levels finished before the interruption report their last epoch again.
      if (progress)
        for (int l = 1; l < start_level && l <= 2; ++l)
          progress({l, l == 1 ? o.epochs1 : o.epochs2, l == 1 ? o.epochs1 : o.epochs2, last_loss[l]});
    }
  }
  auto save_checkpoint = [&](int level, int epoch) {
    if (checkpoint.empty()) return;
    torch::serialize::OutputArchive ar, a1, a2;
    ar.write("train_meta", meta);
    ar.write("train_key", key);
    ar.write("where", torch::tensor({int64_t(level), int64_t(epoch)}, torch::kInt64));
    m.write(ar);
    opt1.save(a1);
    opt2.save(a2);
    ar.write("opt1", a1);
    ar.write("opt2", a2);
    if (level == 1) ar.write("lambda", lambda);
    ar.write("last_loss", torch::tensor({0.0, last_loss[1], last_loss[2]}, torch::kFloat64));
    atomic_save(ar, checkpoint);
  };

  for (int level = start_level; level <= 2; ++level) {
    const int epochs = level == 1 ? o.epochs1 : o.epochs2;
    torch::optim::Adam& opt = level == 1 ? opt1 : opt2;
    torch::Tensor x0bar;  // level-1 reconstruction of all X (level 2)
    if (level == 2) {
      torch::NoGradGuard ng;
      x0bar = m.dec1(m.enc1(X));
    }
    for (int epoch = (level == start_level ? start_epoch : 0); epoch < epochs; ++epoch) {
      if (level == 1 && (epoch % 50 == 0 || !lambda.defined()))
        lambda = locality_weights(m.C, m.K, m.V, adj, reference, o.dmin, o.dmax);
      // The epoch's order depends only on (seed, level, epoch): resumes are exact.
      auto gen = at::make_generator<at::CPUGeneratorImpl>(o.seed * 1000003ull + level * 7919ull + epoch);
      const torch::Tensor order = torch::randperm(N, gen);
      double total = 0;
      for (int64_t b = 0; b < N; b += o.batch) {
        const torch::Tensor idx = order.narrow(0, b, std::min<int64_t>(o.batch, N - b));
        const torch::Tensor xb = X.index_select(0, idx);
        torch::Tensor loss;
        if (level == 1) {
          const torch::Tensor out = m.dec1(m.enc1(xb));
          const torch::Tensor rec = (out - xb).pow(2).sum() / double(xb.size(0));
          const torch::Tensor group = m.C.view({m.K, m.V, 9}).pow(2).sum(-1).add(1e-12).sqrt();
          loss = rec + o.sparsity / m.K * (lambda * group).sum();
        } else {
          const torch::Tensor base = x0bar.index_select(0, idx);
          const torch::Tensor out = base + m.dec2(m.enc2(xb - base));
          loss = (out - xb).pow(2).sum() / double(xb.size(0));
        }
        opt.zero_grad();
        loss.backward();
        opt.step();
        total += loss.item<double>() * double(xb.size(0));
      }
      last_loss[level] = total / double(N);
      if (!std::isfinite(last_loss[level]))
        throw Error("train-embedding: the level-" + std::to_string(level) + " loss is not finite at epoch " +
                    std::to_string(epoch + 1) + " (diverged; try a smaller --lr)");
      if (progress) progress({level, epoch + 1, epochs, last_loss[level]});
      if ((epoch + 1) % std::max(1, o.checkpoint_every) == 0) save_checkpoint(level, epoch + 1);
    }
    save_checkpoint(level + 1, 0);
  }
  return emb;
}

MatrixXfR BilevelEmbedding::encode(const MatrixXfR& X) const {
  if (X.cols() != 9 * int64_t(impl_->V))
    throw InvalidArgument("encode: features have " + std::to_string(X.cols()) +
                          " columns, expected " + std::to_string(9 * impl_->V));
  torch::NoGradGuard ng;
  return to_eigen(impl_->encode(to_tensor(X)));
}

MatrixXfR BilevelEmbedding::decode(const MatrixXfR& Z) const {
  if (Z.cols() != latent_dim())
    throw InvalidArgument("decode: codes have " + std::to_string(Z.cols()) +
                          " columns, expected " + std::to_string(latent_dim()));
  torch::NoGradGuard ng;
  return to_eigen(impl_->decode(to_tensor(Z)));
}

MatrixXfR BilevelEmbedding::decode_level1(const MatrixXfR& Z) const {
  if (Z.cols() != latent_dim() && Z.cols() != z0())
    throw InvalidArgument("decode_level1: codes have " + std::to_string(Z.cols()) + " columns");
  torch::NoGradGuard ng;
  return to_eigen(impl_->dec1(to_tensor(Z).narrow(1, 0, impl_->K)));
}

MatrixXfR BilevelEmbedding::attention() const { return to_eigen(impl_->mask()); }
int BilevelEmbedding::z0() const { return impl_->K; }
int BilevelEmbedding::z2() const { return impl_->D; }
int BilevelEmbedding::latent_dim() const { return impl_->K * (1 + impl_->D); }
int BilevelEmbedding::num_vertices() const { return impl_->V; }

void BilevelEmbedding::save(const std::string& path) const {
  torch::serialize::OutputArchive ar;
  impl_->write(ar);
  atomic_save(ar, path);
}

BilevelEmbedding BilevelEmbedding::load(const std::string& path, int expected_vertices) {
  torch::serialize::InputArchive ar;
  nn_detail::load_archive(ar, path, "an lcollision embedding");
  torch::Tensor meta;
  try {
    ar.read("meta", meta);
  } catch (const c10::Error&) {
    throw Error(path + ": not an lcollision embedding (no meta record)");
  }
  if (meta.numel() != 4 || meta[0].item<int64_t>() != kFormat)
    throw Error(path + ": unsupported embedding format");
  const int V = int(meta[1].item<int64_t>()), K = int(meta[2].item<int64_t>()),
            D = int(meta[3].item<int64_t>());
  if (expected_vertices > 0 && V != expected_vertices)
    throw TopologyError(path + ": embedding is for meshes of " + std::to_string(V) +
                        " vertices, not " + std::to_string(expected_vertices));
  BilevelEmbedding emb;
  emb.impl_ = std::make_unique<Impl>();
  EmbeddingOptions o;
  o.z0 = K, o.z2 = D;
  emb.impl_->init(V, K, D, o);
  try {
    emb.impl_->read(ar);
  } catch (const c10::Error& e) {
    throw Error(path + ": damaged embedding (" + e.what_without_backtrace() + ")");
  }
  return emb;
}

}  // namespace lcol

namespace lcol {

AffineDecoder BilevelEmbedding::affine_decoder() const {
  const int L = latent_dim();
  MatrixXfR Z = MatrixXfR::Zero(L + 1, L);  // row 0: the origin, row 1 + l: e_l
  for (int l = 0; l < L; ++l) Z(l + 1, l) = 1.0f;
  const MatrixXfR X = decode(Z);
  MatrixXfR A = X.bottomRows(L).rowwise() - X.row(0);
  return AffineDecoder(std::move(A), X.row(0));
}

}  // namespace lcol
