// Stage 2: the learned self-collision detector (libtorch). See detector.h for the model.
#include "nn/detector.h"

#include <ATen/CPUGeneratorImpl.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <numeric>
#include <random>

#include "collision/contacts.h"
#include "mesh/errors.h"
#include "nn/torch_util.h"

namespace lcol {

namespace {

using nn_detail::atomic_save;
using nn_detail::set_torch_threads;
using nn_detail::to_tensor;

constexpr int64_t kFormat = 1;          // one network
constexpr int64_t kEnsembleFormat = 2;  // an ensemble (older readers refuse it)

torch::Generator make_gen(std::uint64_t seed) {
  return at::make_generator<at::CPUGeneratorImpl>(seed);
}

int64_t double_bits(double x) {
  int64_t b;
  std::memcpy(&b, &x, sizeof b);
  return b;
}

}  // namespace

void apply_detector_size(const std::string& name, DetectorNetOptions& o) {
  if (name == "full") {
    o.cse_hidden = {512, 256, 256};
    o.cp_hidden = {512, 256, 256, 128};
    o.classifier_hidden = {64, 64};
  } else if (name == "compact") {
    o.cse_hidden = {256, 128};
    o.cp_hidden = {128, 64};
    o.classifier_hidden = {32};
  } else {
    throw InvalidArgument("unknown detector size '" + name + "' (full, compact)");
  }
}

std::vector<int> parse_widths(const std::string& list, bool allow_empty) {
  std::vector<int> w;
  if (list.empty()) {
    if (allow_empty) return w;
    throw InvalidArgument("layer widths: empty list (expected e.g. 256,128)");
  }
  size_t at = 0;
  while (at <= list.size()) {
    const size_t comma = std::min(list.find(',', at), list.size());
    const std::string item = list.substr(at, comma - at);
    size_t used = 0;
    long v = 0;
    try {
      v = std::stol(item, &used);
    } catch (const std::logic_error&) {
      used = 0;
    }
    if (item.empty() || used != item.size() || v <= 0 || v > (1 << 20))
      throw InvalidArgument("layer widths '" + list + "': expected positive integers separated by commas");
    w.push_back(int(v));
    at = comma + 1;
  }
  return w;
}

DetectorVariant parse_detector_variant(const std::string& n) {
  if (n == "ours") return DetectorVariant::Ours;
  if (n == "entropy+pd") return DetectorVariant::EntropyPD;
  if (n == "entropy+rank") return DetectorVariant::EntropyRank;
  if (n == "entropy") return DetectorVariant::Entropy;
  if (n == "nd") return DetectorVariant::ND;
  throw InvalidArgument("unknown detector variant '" + n +
                        "' (ours, entropy+pd, entropy+rank, entropy, nd)");
}

std::string to_string(DetectorVariant v) {
  switch (v) {
    case DetectorVariant::Ours: return "ours";
    case DetectorVariant::EntropyPD: return "entropy+pd";
    case DetectorVariant::EntropyRank: return "entropy+rank";
    case DetectorVariant::Entropy: return "entropy";
    case DetectorVariant::ND: return "nd";
  }
  return "?";
}

Activation parse_activation(const std::string& n) {
  if (n == "relu") return Activation::ReLU;
  if (n == "silu") return Activation::SiLU;
  if (n == "softplus") return Activation::Softplus;
  throw InvalidArgument("unknown activation '" + n + "' (relu, silu, softplus)");
}

PdTarget parse_pd_target(const std::string& n) {
  if (n == "energy") return PdTarget::Energy;
  if (n == "depth") return PdTarget::Depth;
  throw InvalidArgument("unknown PD target '" + n + "' (energy, depth)");
}

std::string to_string(PdTarget t) { return t == PdTarget::Depth ? "depth" : "energy"; }

std::string to_string(Activation a) {
  switch (a) {
    case Activation::ReLU: return "relu";
    case Activation::SiLU: return "silu";
    case Activation::Softplus: return "softplus";
  }
  return "?";
}

struct CollisionDetectorNet::Impl : torch::nn::Module {
  int L = 0, K = 0, D = 0;
  DetectorNetOptions options;
  double scale = 1, alpha = 0;
  int64_t n_samples = 0;
  std::vector<int64_t> train_idx, val_idx;
  std::string fingerprint;                          // of the stage-1 model (may be empty)
  torch::Tensor zmean, zstd;                       // [L] standardisation of the codes
  std::vector<torch::Tensor> cse_w, cse_b;          // [in, out], [out]
  std::vector<torch::Tensor> cp_w, cp_b;            // [K, in, out], [K, 1, out]
  std::vector<torch::Tensor> cls_w, cls_b;          // [in, out], [out]
  torch::Tensor nd_w, nd_b;                         // nd head [S0, 1], [1]
  torch::Tensor cl_w, cl_b;                         // clearance head [S0, 1], [1] (w_clear > 0)
  double clear_scale = 1;                           // clearance per normalised unit
  int regions = 0;                                  // contact regions R (w_contact > 0)
  torch::Tensor ct_w, ct_b;                         // contact head [S0, T], [T], T = R (R + 1) / 2

  bool nd() const { return options.variant == DetectorVariant::ND; }
  bool has_clear() const { return options.w_clear > 0; }
  bool has_contact() const { return options.w_contact > 0; }
  int64_t contact_types() const { return lcol::contact_types(regions); }

  // Parameters drawn like torch::nn::Linear's default, U(-1/sqrt(in), 1/sqrt(in)), from a
  // generator of the seed only.
  // contact_regions: R of the contact head (with o.w_contact > 0, else ignored).
  void init(int l, int k, const DetectorNetOptions& o, int contact_regions = 0) {
    L = l, K = k, D = (l - k) / k, options = o;
    regions = o.w_contact > 0 ? contact_regions : 0;
    auto gen = make_gen(o.seed * 0x9E3779B97F4A7C15ull + 1);
    auto uni = [&](std::vector<int64_t> shape, int64_t fan_in) {
      const double b = 1.0 / std::sqrt(double(fan_in));
      return (torch::rand(shape, gen) * 2 - 1) * b;
    };
    zmean = register_buffer("zmean", torch::zeros({L}));
    zstd = register_buffer("zstd", torch::ones({L}));
    int64_t in = L;
    for (size_t i = 0; i < o.cse_hidden.size(); ++i) {
      const int64_t out = o.cse_hidden[i];
      cse_w.push_back(register_parameter("cse_w" + std::to_string(i), uni({in, out}, in)));
      cse_b.push_back(register_parameter("cse_b" + std::to_string(i), uni({out}, in)));
      in = out;
    }
    const int64_t s0 = in;
    int64_t cls_in = K;
    if (nd()) {
      nd_w = register_parameter("nd_w", uni({s0, 1}, s0));
      nd_b = register_parameter("nd_b", uni({1}, s0));
      cls_in = 1;
    } else {
      in = s0 + D;
      std::vector<int> widths = o.cp_hidden;
      widths.push_back(1);
      for (size_t i = 0; i < widths.size(); ++i) {
        const int64_t out = widths[i];
        cp_w.push_back(register_parameter("cp_w" + std::to_string(i), uni({K, in, out}, in)));
        cp_b.push_back(register_parameter("cp_b" + std::to_string(i), uni({K, 1, out}, in)));
        in = out;
      }
    }
    in = cls_in + (has_clear() ? 1 : 0);
    std::vector<int> widths = o.classifier_hidden;
    widths.push_back(1);
    // With the contact head the noisy OR of the types is the classifier: no classifier MLP.
    for (size_t i = 0; !has_contact() && i < widths.size(); ++i) {
      const int64_t out = widths[i];
      cls_w.push_back(register_parameter("cls_w" + std::to_string(i), uni({in, out}, in)));
      cls_b.push_back(register_parameter("cls_b" + std::to_string(i), uni({out}, in)));
      in = out;
    }
    if (has_clear()) {  // drawn last: the other parameters are drawn as without the head
      cl_w = register_parameter("cl_w", uni({s0, 1}, s0));
      cl_b = register_parameter("cl_b", uni({1}, s0));
    }
    if (has_contact()) {
      ct_w = register_parameter("ct_w", uni({s0, contact_types()}, s0));
      ct_b = register_parameter("ct_b", uni({contact_types()}, s0));
    }
  }

  // x is a layer's fresh output that the caller does not use afterwards.
  torch::Tensor act(torch::Tensor x) const {
    // Inference (no autograd graph): in place, no new activation tensor per layer.
    if (!torch::GradMode::is_enabled() && options.activation == Activation::ReLU)
      return x.relu_();
    switch (options.activation) {
      case Activation::ReLU: return torch::relu(x);
      case Activation::SiLU: return torch::silu(x);
      case Activation::Softplus: return torch::softplus(x);
    }
    return x;
  }

  struct Out {
    torch::Tensor S;     // [B, K] (undefined for nd)
    torch::Tensor ssum;  // [B]
    torch::Tensor logit; // [B]
    torch::Tensor clear; // [B] normalised predicted clearance (undefined without the head)
    torch::Tensor types; // [B, T] contact-type logits (undefined without the contact head)
  };

  // The trunk (CSE layers): standardised codes [B, L] -> S0 [B, cse_hidden.back()].
  torch::Tensor trunk(const torch::Tensor& zs) const {
    torch::Tensor h = zs;
    for (size_t i = 0; i < cse_w.size(); ++i) h = act(torch::addmm(cse_b[i], h, cse_w[i]));
    return h;
  }

  // zs: standardised codes [B, L].
  Out forward(const torch::Tensor& zs) const {
    const int64_t B = zs.size(0);
    const torch::Tensor h = trunk(zs);
    Out o;
    if (has_clear()) o.clear = torch::addmm(cl_b, h, cl_w).squeeze(1);
    torch::Tensor cls;
    if (nd()) {
      o.ssum = torch::addmm(nd_b, h, nd_w).squeeze(1);
      cls = o.ssum.unsqueeze(1);
    } else {
      // The K predictors as batched products on x_k = (S0, Z_k). The first layer splits its
      // weights: S0 is the same for every k, so S0 W_k[:S0] is one wide product
      // [B, S0] x [S0, K out] instead of K narrow ones on K copies of S0.
      const int64_t s0 = h.size(1);
      const torch::Tensor zk = zs.narrow(1, K, int64_t(K) * D).reshape({B, K, D}).transpose(0, 1);
      const torch::Tensor& w0 = cp_w[0];  // [K, S0 + D, out]
      const int64_t out0 = w0.size(2);
      const torch::Tensor wh = w0.narrow(1, 0, s0).permute({1, 0, 2}).reshape({s0, K * out0});
      torch::Tensor x = torch::mm(h, wh).view({B, K, out0}).transpose(0, 1);  // [K, B, out]
      x = torch::baddbmm(x + cp_b[0], zk, w0.narrow(1, s0, D));
      for (size_t i = 1; i < cp_w.size(); ++i) x = torch::baddbmm(cp_b[i], act(x), cp_w[i]);
      o.S = x.squeeze(2).transpose(0, 1);  // [B, K]
      o.ssum = o.S.sum(1);
      cls = o.S;
    }
    if (has_contact()) {
      // Noisy OR: log P(free) = sum_t log(1 - p_t); logit = log(1 - P(free)) - log P(free).
      // P(free) is capped at 1 - 1e-6 (logit >= -13.8) so that the log stays finite.
      o.types = torch::addmm(ct_b, h, ct_w);
      const torch::Tensor log_free = torch::log_sigmoid(-o.types).sum(1).clamp_max(-1e-6);
      o.logit = torch::log(-torch::expm1(log_free)) - log_free;
      return o;
    }
    if (has_clear()) cls = torch::cat({cls, o.clear.unsqueeze(1)}, 1);
    for (size_t i = 0; i < cls_w.size(); ++i) {
      cls = torch::addmm(cls_b[i], cls, cls_w[i]);
      if (i + 1 < cls_w.size()) cls = act(cls);
    }
    o.logit = cls.squeeze(1);
    return o;
  }

  torch::Tensor standardise(const torch::Tensor& z) const { return (z - zmean) / zstd; }

  // An ensemble's further members (same L, K and variant); empty for one network.
  std::vector<std::shared_ptr<const Impl>> members;

  // Raw codes [B, L] -> the outputs of this network, or of the ensemble: the mean logit, and
  // the mean energies in this network's normalised unit (each member's scaled by its own).
  Out evaluate_raw(const torch::Tensor& z) const {
    Out o = forward(standardise(z));
    if (members.empty()) return o;
    o.clear = torch::Tensor();  // an ensemble reports no clearance and no contact types
    o.types = torch::Tensor();
    for (const auto& m : members) {
      const Out q = m->forward(m->standardise(z));
      const double r = m->scale / scale;
      o.logit = o.logit + q.logit;
      o.ssum = o.ssum + q.ssum * r;
      if (o.S.defined()) o.S = o.S + q.S * r;
    }
    const double n = double(members.size() + 1);
    o.logit = o.logit / n;
    o.ssum = o.ssum / n;
    if (o.S.defined()) o.S = o.S / n;
    return o;
  }

  torch::Tensor meta() const {
    std::vector<int64_t> m = {kFormat, L, K, D, int64_t(options.variant),
                              int64_t(options.activation)};
    for (const auto* v : {&options.cse_hidden, &options.cp_hidden, &options.classifier_hidden}) {
      m.push_back(int64_t(v->size()));
      m.insert(m.end(), v->begin(), v->end());
    }
    m.push_back(options.epochs);
    m.push_back(options.batch);
    m.push_back(int64_t(options.seed));
    m.push_back(options.total_abs);
    m.push_back(n_samples);
    // Since session 11, only for depth targets or (session 12) the contact head, which also
    // appends R (other detectors keep the older header).
    if (options.pd_target == PdTarget::Depth || has_contact()) m.push_back(int64_t(options.pd_target));
    if (has_contact()) m.push_back(regions);
    return torch::tensor(m, torch::kInt64);
  }
  torch::Tensor reals() const {
    // 7 reals up to session 4; lr_final and weight_decay since; w_clear and clear_scale only
    // with the clearance head (load reads all three forms; older readers refuse 11).
    std::vector<double> r = {scale, alpha, options.lr, options.train_fraction, options.w_pd,
                             options.w_rank, options.w_entropy, options.lr_final,
                             options.weight_decay};
    if (has_clear()) r.push_back(options.w_clear), r.push_back(clear_scale);
    if (has_contact()) r.push_back(options.w_contact);  // the header says whether it is there
    return torch::tensor(r, torch::kFloat64);
  }

  void write_weights(torch::serialize::OutputArchive& ar) const {
    for (const auto& p : named_parameters()) ar.write(p.key(), p.value());
    for (const auto& b : named_buffers()) ar.write(b.key(), b.value());
  }
  void read_weights(torch::serialize::InputArchive& ar) {
    torch::NoGradGuard ng;
    auto copy = [&](const std::string& key, torch::Tensor dst) {
      torch::Tensor t;
      ar.read(key, t);
      if (!t.sizes().equals(dst.sizes())) throw Error("tensor " + key + " has the wrong shape");
      dst.copy_(t);
    };
    for (auto& p : named_parameters()) copy(p.key(), p.value());
    for (auto& b : named_buffers()) copy(b.key(), b.value());
  }
};

CollisionDetectorNet::CollisionDetectorNet() = default;
CollisionDetectorNet::~CollisionDetectorNet() = default;
CollisionDetectorNet::CollisionDetectorNet(CollisionDetectorNet&&) noexcept = default;
CollisionDetectorNet& CollisionDetectorNet::operator=(CollisionDetectorNet&&) noexcept = default;

namespace {

void check_samples(const LabelledSamples& s, int L, int K, const char* what) {
  const int64_t M = s.zall.rows();
  if (s.zall.cols() != L)
    throw InvalidArgument(std::string(what) + ": codes have " + std::to_string(s.zall.cols()) +
                          " columns, expected latent_dim " + std::to_string(L));
  if (s.domain_energy.cols() != K)
    throw InvalidArgument(std::string(what) + ": domain_energy has " +
                          std::to_string(s.domain_energy.cols()) + " columns, expected z0 " +
                          std::to_string(K));
  if (s.domain_energy.rows() != M || s.energy.size() != M || s.colliding.size() != M)
    throw InvalidArgument(std::string(what) + ": zall, domain_energy, energy and colliding " +
                          "have different numbers of rows");
  if (!s.zall.allFinite() || !s.domain_energy.allFinite() || !s.energy.allFinite())
    throw InvalidArgument(std::string(what) + ": samples contain NaN or infinite values");
}

void check_options(const DetectorNetOptions& o) {
  auto positive = [](const std::vector<int>& v) {
    return std::all_of(v.begin(), v.end(), [](int x) { return x > 0; });
  };
  if (o.cse_hidden.empty() || !positive(o.cse_hidden) || !positive(o.cp_hidden) ||
      !positive(o.classifier_hidden))
    throw InvalidArgument("train-detector: hidden layer widths must be positive (CSE needs one)");
  if (o.epochs < 0 || o.batch < 1 || !(o.lr > 0) || !(o.train_fraction > 0 && o.train_fraction <= 1))
    throw InvalidArgument("train-detector: need epochs >= 0, batch >= 1, lr > 0, 0 < train_fraction <= 1");
  if (!(o.lr_final >= 0 && o.lr_final <= 1))
    throw InvalidArgument("train-detector: the final learning-rate factor must be in [0, 1], not " +
                          std::to_string(o.lr_final));
  if (!(o.weight_decay >= 0) || !std::isfinite(o.weight_decay))
    throw InvalidArgument("train-detector: weight decay must be finite and >= 0, not " +
                          std::to_string(o.weight_decay));
  if (!(o.w_clear >= 0) || !std::isfinite(o.w_clear))
    throw InvalidArgument("train-detector: the clearance weight must be finite and >= 0, not " +
                          std::to_string(o.w_clear));
  if (!(o.w_contact >= 0) || !std::isfinite(o.w_contact))
    throw InvalidArgument("train-detector: the contact weight must be finite and >= 0, not " +
                          std::to_string(o.w_contact));
  const int64_t np = o.pretrain_codes ? o.pretrain_codes->rows() : 0;
  const int64_t nt = o.pretrain_targets ? o.pretrain_targets->rows() : 0;
  if (np != nt)
    throw InvalidArgument("train-detector: " + std::to_string(np) + " pretraining codes but " +
                          std::to_string(nt) + " rows of pretraining targets");
  if (np > 0) {
    if (o.pretrain_targets->cols() < 1)
      throw InvalidArgument("train-detector: pretraining targets need at least one column");
    if (!o.pretrain_codes->allFinite() || !o.pretrain_targets->allFinite())
      throw InvalidArgument("train-detector: pretraining codes or targets are not all finite");
    if (o.pretrain_epochs < 1 || o.pretrain_batch < 1)
      throw InvalidArgument("train-detector: need pretrain_epochs >= 1 and pretrain_batch >= 1 (got " +
                            std::to_string(o.pretrain_epochs) + ", " + std::to_string(o.pretrain_batch) + ")");
    if (!o.init.empty())
      throw InvalidArgument("train-detector: pretraining and a warm start (--init) exclude each other: "
                            "the init's trunk is trained already");
  }
}

// Checksum of the pretraining set (guards resumes against other codes or targets).
double pretrain_signature(const DetectorNetOptions& o) {
  const MatrixXfR& C = *o.pretrain_codes;
  const MatrixXfR& A = *o.pretrain_targets;
  double a = double(o.pretrain_epochs) + 1e-3 * double(o.pretrain_batch);
  for (Eigen::Index i = 0; i < C.rows(); ++i)
    a += double(i % 7 + 1) * double(C.row(i).sum()) + double(i % 5 + 1) * double(A.row(i).sum());
  return a;
}

// Energies (squared mesh units) -> depth-norm targets in place: each domain energy e_k ->
// sqrt(max(e_k, 0)), each total -> the sum of its row (the Ssum that L_PD asks for).
void depth_norm_targets(MatrixXfR& domain_energy, Eigen::VectorXd& energy) {
  for (Eigen::Index i = 0; i < domain_energy.rows(); ++i) {
    double t = 0;
    for (Eigen::Index k = 0; k < domain_energy.cols(); ++k) {
      const float d = std::sqrt(std::max(domain_energy(i, k), 0.0f));
      domain_energy(i, k) = d;
      t += d;
    }
    energy[i] = domain_energy.cols() ? t : std::sqrt(std::max(energy[i], 0.0));
  }
}

// The cosine schedule's rate at `step` of `total` steps (constant when lr_final == 1).
double scheduled_lr(const DetectorNetOptions& o, int64_t step, int64_t total) {
  if (o.lr_final >= 1 || total <= 1) return o.lr;
  const double t = double(step) / double(total - 1);
  return o.lr * (o.lr_final + (1 - o.lr_final) * 0.5 * (1 + std::cos(M_PI * t)));
}

// Mean |x_i - x_j| over all pairs i != j (sorted prefix sums, O(n log n)).
double mean_abs_difference(std::vector<double> x) {
  const size_t n = x.size();
  if (n < 2) return 0;
  std::sort(x.begin(), x.end());
  long double s = 0;
  for (size_t i = 0; i < n; ++i) s += (long double)x[i] * (2.0L * i - (n - 1));
  return double(2 * s / ((long double)n * (n - 1)));
}

// Sum over the rows of a tensor-free checksum of the data (guards resumes against other data).
double data_signature(const LabelledSamples& s) {
  double a = 0;
  for (int64_t i = 0; i < s.zall.rows(); ++i) {
    a += (i % 7 + 1) * double(s.zall.row(i).sum()) + (i % 5 + 1) * 1e3 * s.energy[i] +
         (i % 3 + 1) * double(s.colliding[i]);
    a += double(s.domain_energy.row(i).sum());
  }
  return a;
}

// A checksum of a detector's weights and buffers (guards checkpoints of warm-started or
// distilled runs against another init or teacher).
double weights_signature(const torch::nn::Module& m) {
  torch::NoGradGuard ng;
  double a = 0;
  int i = 0;
  for (const auto& p : m.named_parameters()) {
    const torch::Tensor t = p.value().to(torch::kFloat64);
    a += (++i) * t.sum().item<double>() + 0.5 * t.abs().sum().item<double>();
  }
  for (const auto& b : m.named_buffers())
    a += (++i) * b.value().to(torch::kFloat64).sum().item<double>();
  return a;
}

// The pretraining phase (DetectorNetOptions::pretrain_codes): fits m's trunk and a linear head
// to the standardised targets; m's code standardisation is set already.
void pretrain_trunk(CollisionDetectorNet::Impl& m, const DetectorNetOptions& o,
                    const std::function<void(const DetectorProgress&)>& progress) {
  const MatrixXfR& Araw = *o.pretrain_targets;
  const int64_t N = Araw.rows();
  std::vector<int64_t> keep;
  Eigen::VectorXd mean(Araw.cols()), sd(Araw.cols());
  for (Eigen::Index c = 0; c < Araw.cols(); ++c) {
    const Eigen::VectorXd col = Araw.col(c).cast<double>();
    mean[c] = col.mean();
    sd[c] = N > 1 ? std::sqrt((col.array() - mean[c]).square().sum() / double(N - 1)) : 0.0;
    if (sd[c] > 1e-6) keep.push_back(c);
  }
  if (keep.empty()) return;  // nothing varies: nothing to learn
  const int64_t A = int64_t(keep.size());
  torch::Tensor targets = torch::empty({N, A}, torch::kFloat32);
  {
    float* t = targets.data_ptr<float>();
    for (int64_t i = 0; i < N; ++i)
      for (int64_t k = 0; k < A; ++k)
        t[i * A + k] = float((double(Araw(i, keep[size_t(k)])) - mean[keep[size_t(k)]]) / sd[keep[size_t(k)]]);
  }
  const torch::Tensor Z = m.standardise(to_tensor(*o.pretrain_codes)).detach();
  const int64_t s0 = o.cse_hidden.back();
  auto gen = make_gen(o.seed * 0x9E3779B97F4A7C15ull + 17);
  const double bound = 1.0 / std::sqrt(double(s0));
  torch::Tensor w = ((torch::rand({s0, A}, gen) * 2 - 1) * bound).requires_grad_(true);
  torch::Tensor b = ((torch::rand({A}, gen) * 2 - 1) * bound).requires_grad_(true);
  std::vector<torch::Tensor> params;
  for (size_t i = 0; i < m.cse_w.size(); ++i) params.push_back(m.cse_w[i]), params.push_back(m.cse_b[i]);
  params.push_back(w);
  params.push_back(b);
  std::unique_ptr<torch::optim::Optimizer> opt;
  if (o.weight_decay > 0)
    opt = std::make_unique<torch::optim::AdamW>(params, torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay));
  else
    opt = std::make_unique<torch::optim::Adam>(params, torch::optim::AdamOptions(o.lr));
  const int64_t bs = o.pretrain_batch, steps_per_epoch = (N + bs - 1) / bs;
  const int64_t total = steps_per_epoch * int64_t(o.pretrain_epochs);
  for (int epoch = 0; epoch < o.pretrain_epochs; ++epoch) {
    auto egen = make_gen(o.seed * 1000003ull + 15485863ull * (epoch + 1));
    const torch::Tensor order = torch::randperm(N, egen);
    double tot = 0;
    for (int64_t s = 0; s < N; s += bs) {
      const int64_t nb = std::min<int64_t>(bs, N - s);
      if (o.lr_final < 1)
        for (auto& g : opt->param_groups())
          g.options().set_lr(scheduled_lr(o, int64_t(epoch) * steps_per_epoch + s / bs, total));
      const torch::Tensor idx = order.narrow(0, s, nb);
      const torch::Tensor pred = torch::addmm(b, m.trunk(Z.index_select(0, idx)), w);
      const torch::Tensor loss = (pred - targets.index_select(0, idx)).pow(2).mean();
      opt->zero_grad();
      loss.backward();
      opt->step();
      tot += loss.item<double>() * double(nb);
    }
    DetectorProgress p;
    p.pretraining = true;
    p.epoch = epoch + 1, p.epochs = o.pretrain_epochs, p.loss = tot / double(N);
    if (!std::isfinite(p.loss))
      throw Error("train-detector: the pretraining loss is not finite at epoch " + std::to_string(epoch + 1) +
                  " (diverged; try a smaller --lr)");
    if (progress) progress(p);
  }
}

}  // namespace

CollisionDetectorNet CollisionDetectorNet::train(
    const LabelledSamples& given, int z0, const DetectorNetOptions& o,
    const std::string& checkpoint, const std::function<void(const DetectorProgress&)>& progress) {
  // Depth targets: train on a copy whose energies are depth norms (checked like the input).
  LabelledSamples depth_copy;
  if (o.pd_target == PdTarget::Depth) {
    check_samples(given, int(given.zall.cols()), z0, "train-detector");
    depth_copy = given;
    depth_norm_targets(depth_copy.domain_energy, depth_copy.energy);
  }
  const LabelledSamples& samples = o.pd_target == PdTarget::Depth ? depth_copy : given;
  const int L = int(samples.zall.cols()), K = z0;
  if (K < 1 || L <= K || (L - K) % K != 0)
    throw InvalidArgument("train-detector: latent_dim " + std::to_string(L) +
                          " is not z0 (1 + D) for z0 = " + std::to_string(K));
  check_samples(samples, L, K, "train-detector");
  check_options(o);
  const int64_t M = samples.size();
  if (M < 2) throw InvalidArgument("train-detector: need at least 2 samples");
  if (o.w_clear > 0 && samples.clearance.size() != M)
    throw InvalidArgument("train-detector: a clearance weight needs samples labelled with their clearance "
                          "(augment --clearance); these have " + std::to_string(samples.clearance.size()) +
                          " clearances for " + std::to_string(M) + " samples");
  if (o.w_clear > 0 && !samples.clearance.allFinite())
    throw InvalidArgument("train-detector: the samples' clearances are not all finite");
  if (o.w_contact > 0 && (samples.contact_regions < 1 || samples.contacts.rows() != M ||
                          samples.contacts.cols() != contact_row_bytes(samples.contact_regions)))
    throw InvalidArgument("train-detector: a contact weight needs samples labelled with their contact types "
                          "(augment --contacts R); these have " + std::to_string(samples.contacts.rows()) +
                          " contact rows of " + std::to_string(samples.contacts.cols()) + " bytes (R = " +
                          std::to_string(samples.contact_regions) + ") for " + std::to_string(M) + " samples");
  set_torch_threads(o.threads);

  if (!o.teacher.empty() && !(o.distill >= 0 && o.distill <= 1))
    throw InvalidArgument("train-detector: distillation weight must be in [0, 1]");
  const int64_t NT = o.transfer ? o.transfer->rows() : 0;
  if (NT > 0 && o.teacher.empty())
    throw InvalidArgument("train-detector: transfer codes need a teacher (their only targets)");
  if (NT > 0 && o.transfer->cols() != L)
    throw InvalidArgument("train-detector: transfer codes have " + std::to_string(o.transfer->cols()) +
                          " columns, the samples " + std::to_string(L));
  if (NT > 0 && !o.transfer->allFinite())
    throw InvalidArgument("train-detector: transfer codes are not all finite");
  // Warm start: the same architecture, checked before anything is trained.
  std::unique_ptr<CollisionDetectorNet> init;
  if (!o.init.empty()) {
    init = std::make_unique<CollisionDetectorNet>(load(o.init, L, K));
    if (init->ensemble_size() > 1)
      throw InvalidArgument("train-detector: --init " + o.init + " is an ensemble of " +
                            std::to_string(init->ensemble_size()) + " detectors; a warm start needs one");
    const DetectorNetOptions& io = init->options();
    auto widths = [](const std::vector<int>& v) {
      std::string s;
      for (int x : v) s += (s.empty() ? "" : ",") + std::to_string(x);
      return s;
    };
    std::string diff;
    if (io.variant != o.variant) diff = "variant " + to_string(io.variant) + " vs " + to_string(o.variant);
    else if (io.activation != o.activation)
      diff = "activation " + to_string(io.activation) + " vs " + to_string(o.activation);
    else if (io.cse_hidden != o.cse_hidden)
      diff = "CSE widths " + widths(io.cse_hidden) + " vs " + widths(o.cse_hidden);
    else if (io.cp_hidden != o.cp_hidden)
      diff = "CP widths " + widths(io.cp_hidden) + " vs " + widths(o.cp_hidden);
    else if (io.classifier_hidden != o.classifier_hidden)
      diff = "classifier widths " + widths(io.classifier_hidden) + " vs " + widths(o.classifier_hidden);
    else if (io.pd_target != o.pd_target)
      diff = "PD target " + to_string(io.pd_target) + " vs " + to_string(o.pd_target);
    else if ((io.w_clear > 0) != (o.w_clear > 0))
      diff = std::string("clearance head ") + (io.w_clear > 0 ? "yes" : "no") + " vs " + (o.w_clear > 0 ? "yes" : "no");
    else if (init->contact_regions() != (o.w_contact > 0 ? samples.contact_regions : 0))
      diff = "contact regions " + std::to_string(init->contact_regions()) + " vs " +
             std::to_string(o.w_contact > 0 ? samples.contact_regions : 0);
    if (!diff.empty())
      throw InvalidArgument("train-detector: --init " + o.init + " has another architecture (" + diff +
                            "); a warm start needs the same one");
  }
  std::unique_ptr<CollisionDetectorNet> teacher;
  if (!o.teacher.empty()) teacher = std::make_unique<CollisionDetectorNet>(load(o.teacher, L, K));
  Eigen::VectorXf teacher_p;
  if (teacher) {
    teacher_p = teacher->probabilities(samples.zall);
  }
  CollisionDetectorNet net;
  net.impl_ = std::make_unique<Impl>();
  Impl& m = *net.impl_;
  m.init(L, K, o, samples.contact_regions);
  m.options.transfer.reset();  // not stored with the detector
  m.options.pretrain_codes.reset();
  m.options.pretrain_targets.reset();
  const bool pretraining = o.pretrain_codes && o.pretrain_codes->rows() > 0;
  if (pretraining && o.pretrain_codes->cols() != L)
    throw InvalidArgument("train-detector: pretraining codes have " + std::to_string(o.pretrain_codes->cols()) +
                          " columns, the samples " + std::to_string(L));
  m.n_samples = M;
  if (init) {
    torch::NoGradGuard ng;
    const Impl& src = *init->impl_;
    const auto sp = src.named_parameters(), dp = m.named_parameters();
    for (const auto& p : dp) p.value().copy_(sp[p.key()]);
    const auto sb = src.named_buffers(), db = m.named_buffers();
    for (const auto& b : db) b.value().copy_(sb[b.key()]);
  }

  // Seeded split (stored with the detector).
  {
    const torch::Tensor perm = torch::randperm(M, make_gen(o.seed * 1000003ull + 99991ull));
    const int64_t ntr = std::clamp<int64_t>(std::llround(o.train_fraction * double(M)), 1,
                                            o.train_fraction >= 1 ? M : M - 1);
    const int64_t* p = perm.data_ptr<int64_t>();
    m.train_idx.assign(p, p + ntr);
    m.val_idx.assign(p + ntr, p + M);
    std::sort(m.train_idx.begin(), m.train_idx.end());
    std::sort(m.val_idx.begin(), m.val_idx.end());
  }
  const int64_t ntr = int64_t(m.train_idx.size());

  // Energy scale: the mean energy of the colliding (energy > 0) training samples (a warm
  // start keeps the init's scale, margin and standardisation).
  if (init) {
    m.scale = init->impl_->scale;
    m.alpha = init->impl_->alpha;
    m.clear_scale = init->impl_->clear_scale;
  } else {
    double s = 0;
    int64_t n = 0;
    for (int64_t i : m.train_idx)
      if (samples.energy[i] > 0) s += samples.energy[i], ++n;
    m.scale = n > 0 && s > 0 ? s / double(n) : 1.0;
  }
  if (!init) {
    std::vector<double> e;
    e.reserve(size_t(ntr));
    for (int64_t i : m.train_idx) e.push_back(samples.energy[i] / m.scale);
    m.alpha = mean_abs_difference(std::move(e));
    // Clearance unit: its std over the training split (1 when constant).
    if (m.has_clear()) {
      double s1 = 0, s2 = 0;
      for (int64_t i : m.train_idx) s1 += samples.clearance[i], s2 += double(samples.clearance[i]) * samples.clearance[i];
      const double n = double(ntr), var = n > 1 ? (s2 - s1 * s1 / n) / (n - 1) : 0;
      m.clear_scale = var > 0 ? std::sqrt(var) : 1.0;
    }
  }

  const torch::Tensor Zraw = to_tensor(samples.zall);
  const torch::Tensor tr_idx = torch::tensor(m.train_idx, torch::kInt64);
  if (!init) {
    torch::NoGradGuard ng;
    const torch::Tensor Ztr = Zraw.index_select(0, tr_idx);
    m.zmean.copy_(Ztr.mean(0));
    const torch::Tensor sd = ntr > 1 ? Ztr.std(0) : torch::ones({L});
    m.zstd.copy_(torch::where(sd > 1e-12, sd, torch::ones_like(sd)));
  }
  const torch::Tensor Z = m.standardise(Zraw).detach();
  const torch::Tensor T = (to_tensor(samples.domain_energy).to(torch::kFloat64) / m.scale).to(torch::kFloat32);
  const torch::Tensor E =
      (torch::from_blob(const_cast<double*>(samples.energy.data()), {M}, torch::kFloat64) / m.scale)
          .to(torch::kFloat32);
  torch::Tensor Y = torch::empty({M}, torch::kFloat32);
  {
    float* y = Y.data_ptr<float>();
    for (int64_t i = 0; i < M; ++i) y[i] = float(samples.colliding[i] != 0);
  }
  const torch::Tensor Yhard = Y;  // validation accuracy: against the exact labels
  if (teacher) {
    Y = torch::empty({M}, torch::kFloat32);
    float* y = Y.data_ptr<float>();
    const double w = o.distill;
    for (int64_t i = 0; i < M; ++i)
      y[i] = float((1 - w) * double(samples.colliding[i] != 0) + w * double(teacher_p[i]));
  }
  const torch::Tensor val_idx = torch::tensor(m.val_idx, torch::kInt64);

  // Transfer codes: standardised like the samples, with the teacher's outputs as targets.
  torch::Tensor Zt, Yt, Et, Tt;
  double transfer_sum = 0;
  if (NT > 0) {
    const MatrixXfR& C = *o.transfer;
    Zt = m.standardise(to_tensor(C)).detach();
    Yt = torch::empty({NT}, torch::kFloat32);
    Et = torch::empty({NT}, torch::kFloat32);
    const bool per_domain = !m.nd() && teacher->variant() != DetectorVariant::ND;
    if (per_domain) Tt = torch::empty({NT, K}, torch::kFloat32);
    for (int64_t b = 0; b < NT; b += 4096) {
      const int64_t c = std::min<int64_t>(4096, NT - b);
      DetectorPrediction p = teacher->predict(C.middleRows(b, c));
      if (o.pd_target == PdTarget::Depth) {  // the teacher's energies as depth norms
        if (per_domain) depth_norm_targets(p.domain_energy, p.energy);
        else for (Eigen::Index i = 0; i < p.energy.size(); ++i) p.energy[i] = std::sqrt(std::max(p.energy[i], 0.0));
      }
      float* yt = Yt.data_ptr<float>() + b;
      float* et = Et.data_ptr<float>() + b;
      for (int64_t i = 0; i < c; ++i) yt[i] = p.probability[i], et[i] = float(p.energy[i] / m.scale);
      if (per_domain)
        Tt.narrow(0, b, c).copy_((to_tensor(p.domain_energy).to(torch::kFloat64) / m.scale).to(torch::kFloat32));
    }
    transfer_sum = C.cast<double>().sum() + double(NT);
  }

  const torch::Tensor meta = m.meta();
  std::vector<int64_t> real_bits = {
      double_bits(m.scale), double_bits(data_signature(samples)), double_bits(o.lr),
      double_bits(o.train_fraction), double_bits(o.w_pd), double_bits(o.w_rank),
      double_bits(o.w_entropy)};
  // Only warm-started or distilled runs record more (plain checkpoints stay as they were).
  if (init) real_bits.push_back(double_bits(weights_signature(*init->impl_)));
  if (teacher) {
    double sig = weights_signature(*teacher->impl_);
    for (const auto& mem : teacher->impl_->members) sig += weights_signature(*mem);
    real_bits.push_back(double_bits(sig));
    real_bits.push_back(double_bits(o.distill));
  }
  if (NT > 0) real_bits.push_back(double_bits(transfer_sum));
  if (pretraining) real_bits.push_back(double_bits(pretrain_signature(o)));
  if (o.pd_target == PdTarget::Depth) real_bits.push_back(double_bits(2.0));
  torch::Tensor C;  // normalised clearance targets
  if (m.has_clear()) {
    C = (torch::from_blob(const_cast<float*>(samples.clearance.data()), {M}, torch::kFloat32)
             .to(torch::kFloat64) / m.clear_scale).to(torch::kFloat32);
    real_bits.push_back(double_bits(o.w_clear));
    real_bits.push_back(double_bits(samples.clearance.cast<double>().sum()));
  }
  // Contact targets: the bit rows as a tensor [M, bytes], unpacked per batch.
  torch::Tensor CT;
  if (m.has_contact()) {
    CT = torch::from_blob(const_cast<std::uint8_t*>(samples.contacts.data()),
                          {M, int64_t(samples.contacts.cols())}, torch::kUInt8).clone();
    double sig = 0;
    for (int64_t i = 0; i < samples.contacts.size(); ++i) sig += double(samples.contacts.data()[i]) * double(i % 13 + 1);
    real_bits.push_back(double_bits(o.w_contact));
    real_bits.push_back(double_bits(double(samples.contact_regions)));
    real_bits.push_back(double_bits(sig));
  }
  const torch::Tensor bit_shifts = torch::arange(8, torch::kUInt8);
  const int64_t n_types = m.contact_types();
  auto contact_targets = [&](const torch::Tensor& idx) {  // [B, T] float 0/1
    const torch::Tensor rows = CT.index_select(0, idx);    // [B, bytes]
    return rows.unsqueeze(2).bitwise_right_shift(bit_shifts).bitwise_and(1)
        .reshape({idx.size(0), -1}).narrow(1, 0, n_types).to(torch::kFloat32);
  };
  // Non-default schedules and decay only (checkpoints of the paper's recipe stay as they were).
  if (o.lr_final != 1 || o.weight_decay != 0) {
    real_bits.push_back(double_bits(o.lr_final));
    real_bits.push_back(double_bits(o.weight_decay));
  }
  const torch::Tensor reals = torch::tensor(real_bits, torch::kInt64);

  std::unique_ptr<torch::optim::Optimizer> opt_owner;
  if (o.weight_decay > 0)
    opt_owner = std::make_unique<torch::optim::AdamW>(
        m.parameters(), torch::optim::AdamWOptions(o.lr).weight_decay(o.weight_decay));
  else
    opt_owner = std::make_unique<torch::optim::Adam>(m.parameters(), torch::optim::AdamOptions(o.lr));
  torch::optim::Optimizer& opt = *opt_owner;
  int start_epoch = 0;
  if (!checkpoint.empty() && std::filesystem::exists(checkpoint)) {
    torch::serialize::InputArchive ar;
    nn_detail::load_archive(ar, checkpoint, "a training checkpoint");
    torch::Tensor saved_meta, saved_reals, where;
    try {
      ar.read("train_meta", saved_meta);
      ar.read("train_reals", saved_reals);
    } catch (const c10::Error&) {
      throw Error(checkpoint + ": not a detector training checkpoint");
    }
    if (!saved_meta.sizes().equals(meta.sizes()) || !saved_meta.equal(meta) ||
        !saved_reals.sizes().equals(reals.sizes()) || !saved_reals.equal(reals))
      throw Error(checkpoint + ": checkpoint is for other data or options; remove it to restart");
    ar.read("where", where);
    start_epoch = int(where[0].item<int64_t>());
    m.read_weights(ar);
    torch::serialize::InputArchive ao;
    ar.read("opt", ao);
    opt.load(ao);
  }
  auto save_checkpoint = [&](int epoch) {
    if (checkpoint.empty()) return;
    torch::serialize::OutputArchive ar, ao;
    ar.write("train_meta", meta);
    ar.write("train_reals", reals);
    ar.write("where", torch::tensor({int64_t(epoch)}, torch::kInt64));
    m.write_weights(ar);
    opt.save(ao);
    ar.write("opt", ao);
    atomic_save(ar, checkpoint);
  };

  const bool use_pd = o.variant == DetectorVariant::Ours || o.variant == DetectorVariant::EntropyPD ||
                      o.variant == DetectorVariant::ND;
  const bool use_rank = o.variant == DetectorVariant::Ours ||
                        o.variant == DetectorVariant::EntropyRank || o.variant == DetectorVariant::ND;
  // Pretraining: only before the first labelled epoch (a checkpoint has the pretrained weights).
  if (pretraining && start_epoch == 0) pretrain_trunk(m, o, progress);
  const float alpha = float(m.alpha);
  const int64_t steps_per_epoch = (ntr + o.batch - 1) / o.batch;
  const int64_t total_steps = steps_per_epoch * int64_t(o.epochs);
  for (int epoch = start_epoch; epoch < o.epochs; ++epoch) {
    // The epoch's order and rank pairs depend only on (seed, epoch): resumes are exact.
    auto gen = make_gen(o.seed * 1000003ull + 7919ull * (epoch + 1));
    const torch::Tensor order = tr_idx.index_select(0, torch::randperm(ntr, gen));
    torch::Tensor torder;
    if (NT > 0) torder = torch::randperm(NT, make_gen(o.seed * 1000003ull + 7919ull * (epoch + 1) + 104729ull));
    double tot = 0, tpd = 0, trank = 0, tent = 0;
    for (int64_t b = 0; b < ntr; b += o.batch) {
      const int64_t nb = std::min<int64_t>(o.batch, ntr - b);
      // A function of the step alone: a resumed run continues the same schedule.
      if (o.lr_final < 1)
        for (auto& g : opt.param_groups())
          g.options().set_lr(scheduled_lr(o, int64_t(epoch) * steps_per_epoch + b / o.batch, total_steps));
      const torch::Tensor idx = order.narrow(0, b, nb);
      // With transfer codes: one forward of the batch and as many transfer rows (wrapping).
      torch::Tensor tidx;
      Impl::Out out, tout;
      if (NT > 0) {
        tidx = torder.index_select(0, torch::arange(b, b + nb, torch::kInt64).remainder(NT));
        const Impl::Out both = m.forward(torch::cat({Z.index_select(0, idx), Zt.index_select(0, tidx)}));
        auto head = [&](const torch::Tensor& t, bool first) {
          return t.defined() && t.numel() > 0 ? t.narrow(0, first ? 0 : nb, nb) : t;
        };
        out.logit = head(both.logit, true), tout.logit = head(both.logit, false);
        out.ssum = head(both.ssum, true), tout.ssum = head(both.ssum, false);
        out.S = head(both.S, true), tout.S = head(both.S, false);
        out.clear = head(both.clear, true);
        out.types = head(both.types, true);
      } else {
        out = m.forward(Z.index_select(0, idx));
      }
      const torch::Tensor e = E.index_select(0, idx);
      const torch::Tensor y = Y.index_select(0, idx);
      torch::Tensor pd = torch::zeros({}), rank = torch::zeros({});
      if (use_pd) {
        const torch::Tensor dt = out.ssum - e;
        pd = (o.total_abs ? dt.abs() : dt.pow(2)).mean();
        if (!m.nd()) pd = pd + (out.S - T.index_select(0, idx)).pow(2).sum(1).mean();
      }
      if (use_rank) {
        const torch::Tensor pj = torch::randperm(nb, gen);
        const torch::Tensor de = e.index_select(0, pj) - e;
        const torch::Tensor ds = out.ssum.index_select(0, pj) - out.ssum;
        const torch::Tensor mask = (de != 0).to(torch::kFloat32);
        rank = (torch::relu(alpha - torch::sign(de) * ds) * mask).sum() / mask.sum().clamp_min(1);
      }
      const torch::Tensor ent = torch::binary_cross_entropy_with_logits(out.logit, y);
      torch::Tensor loss = o.w_entropy * ent;
      if (use_pd) loss = loss + o.w_pd * pd;
      if (use_rank) loss = loss + o.w_rank * rank;
      if (m.has_clear()) loss = loss + o.w_clear * (out.clear - C.index_select(0, idx)).pow(2).mean();
      if (m.has_contact())
        loss = loss + o.w_contact * torch::binary_cross_entropy_with_logits(
                                        out.types, contact_targets(idx), {}, {}, at::Reduction::None)
                                        .sum(1).mean();
      if (NT > 0) {
        loss = loss + o.w_entropy * torch::binary_cross_entropy_with_logits(tout.logit, Yt.index_select(0, tidx));
        if (use_pd) {
          torch::Tensor tpd_t = (tout.ssum - Et.index_select(0, tidx)).pow(2).mean();
          if (Tt.defined()) tpd_t = tpd_t + (tout.S - Tt.index_select(0, tidx)).pow(2).sum(1).mean();
          loss = loss + o.w_pd * tpd_t;
        }
      }
      opt.zero_grad();
      loss.backward();
      opt.step();
      tot += loss.item<double>() * double(nb);
      tpd += pd.item<double>() * double(nb);
      trank += rank.item<double>() * double(nb);
      tent += ent.item<double>() * double(nb);
    }
    DetectorProgress p;
    p.epoch = epoch + 1, p.epochs = o.epochs;
    p.loss = tot / double(ntr), p.pd = tpd / double(ntr), p.rank = trank / double(ntr),
    p.entropy = tent / double(ntr);
    // A diverged run stops here, before its weights reach a checkpoint or a detector file.
    if (!std::isfinite(p.loss))
      throw Error("train-detector: the loss is not finite at epoch " + std::to_string(epoch + 1) +
                  " (diverged; try a smaller --lr or --weight-decay)");
    if (val_idx.numel() > 0) {
      torch::NoGradGuard ng;
      const torch::Tensor logit = m.forward(Z.index_select(0, val_idx)).logit;
      p.val_accuracy =
          ((logit >= 0).to(torch::kFloat32) == Yhard.index_select(0, val_idx)).to(torch::kFloat64).mean().item<double>();
    }
    if ((epoch + 1) % std::max(1, o.checkpoint_every) == 0 || epoch + 1 == o.epochs)
      save_checkpoint(epoch + 1);
    if (progress) progress(p);
  }
  return net;
}

float CollisionDetectorNet::probability(const float* z) const {
  torch::NoGradGuard ng;
  const torch::Tensor t = torch::from_blob(const_cast<float*>(z), {1, impl_->L}, torch::kFloat32);
  return torch::sigmoid(impl_->evaluate_raw(t).logit)[0].item<float>();
}

namespace {
// Rows per forward pass of the batched inference calls. Larger passes spill the activations
// of the K collision predictors ([K, rows, 512] floats, about 20 KB per row at K = 10) out of
// the caches and cost several times more per code: SCAPE's detector on one core (1 MB L2),
// best of 6 interleaved passes over 8192 codes in blocks of 64 / 128 / 256 / 8192 rows: 178 /
// 164 / 495 / 443 us per code (session 8, the machine shared with two trainings; 4096-row
// blocks, the callers' chunk before, were 5x slower than 128). Callers pass any number of rows.
constexpr int64_t kInferenceRows = 128;
}  // namespace

Eigen::VectorXf CollisionDetectorNet::probabilities(const MatrixXfR& Z) const {
  if (Z.cols() != impl_->L)
    throw InvalidArgument("detector: codes have " + std::to_string(Z.cols()) +
                          " columns, expected " + std::to_string(impl_->L));
  torch::NoGradGuard ng;
  Eigen::VectorXf out(Z.rows());
  for (int64_t b = 0; b < Z.rows(); b += kInferenceRows) {
    const int64_t n = std::min<int64_t>(kInferenceRows, Z.rows() - b);
    const torch::Tensor t = torch::from_blob(const_cast<float*>(Z.row(b).data()), {n, Z.cols()}, torch::kFloat32);
    const torch::Tensor p = torch::sigmoid(impl_->evaluate_raw(t).logit).contiguous();
    std::memcpy(out.data() + b, p.data_ptr<float>(), sizeof(float) * size_t(n));
  }
  return out;
}

DetectorPrediction CollisionDetectorNet::predict(const MatrixXfR& Z) const {
  if (Z.cols() != impl_->L)
    throw InvalidArgument("detector: codes have " + std::to_string(Z.cols()) +
                          " columns, expected " + std::to_string(impl_->L));
  torch::NoGradGuard ng;
  const int64_t M = Z.rows();
  const bool depth = impl_->options.pd_target == PdTarget::Depth;
  DetectorPrediction r;
  r.probability.resize(M);
  r.energy.resize(M);
  r.domain_energy.resize(M, 0);
  for (int64_t b = 0; b < M; b += kInferenceRows) {
    const int64_t n = std::min<int64_t>(kInferenceRows, M - b);
    const torch::Tensor t = torch::from_blob(const_cast<float*>(Z.row(b).data()), {n, Z.cols()}, torch::kFloat32);
    const Impl::Out o = impl_->evaluate_raw(t);
    const torch::Tensor p = torch::sigmoid(o.logit).contiguous();
    std::memcpy(r.probability.data() + b, p.data_ptr<float>(), sizeof(float) * size_t(n));
    // Depth targets: e_k = max(S_k, 0)^2, the total their sum (nd: max(Ssum, 0)^2).
    const auto to_energy = [&](const torch::Tensor& x) {
      const torch::Tensor raw = x.to(torch::kFloat64) * impl_->scale;
      return depth ? raw.clamp_min(0).pow(2) : raw;
    };
    const torch::Tensor e =
        (depth && o.S.defined() ? to_energy(o.S).sum(1) : to_energy(o.ssum)).contiguous();
    std::memcpy(r.energy.data() + b, e.data_ptr<double>(), sizeof(double) * size_t(n));
    if (o.S.defined()) {
      const torch::Tensor s = to_energy(o.S).to(torch::kFloat32).contiguous();
      if (r.domain_energy.cols() == 0) r.domain_energy.resize(M, impl_->K);
      std::memcpy(r.domain_energy.row(b).data(), s.data_ptr<float>(), sizeof(float) * size_t(s.numel()));
    }
    if (o.types.defined()) {
      const torch::Tensor q = torch::sigmoid(o.types).contiguous();
      if (r.contact_probability.rows() == 0) r.contact_probability.resize(M, q.size(1));
      std::memcpy(r.contact_probability.row(b).data(), q.data_ptr<float>(), sizeof(float) * size_t(q.numel()));
    }
    if (o.clear.defined()) {
      const torch::Tensor c = (o.clear.to(torch::kFloat64) * impl_->clear_scale).contiguous();
      if (r.clearance.size() == 0) r.clearance.resize(M);
      std::memcpy(r.clearance.data() + b, c.data_ptr<double>(), sizeof(double) * size_t(n));
    }
  }
  if (M == 0 && impl_->options.variant != DetectorVariant::ND) r.domain_energy.resize(0, impl_->K);
  return r;
}

double CollisionDetectorNet::probability_and_gradient(const float* z, float* grad) const {
  torch::AutoGradMode on(true);
  const torch::Tensor t = torch::from_blob(const_cast<float*>(z), {1, impl_->L}, torch::kFloat32)
                              .clone()
                              .requires_grad_(true);
  const torch::Tensor p = torch::sigmoid(impl_->evaluate_raw(t).logit).sum();
  // autograd::grad leaves the parameters' .grad alone (const and thread-safe use).
  const torch::Tensor g = torch::autograd::grad({p}, {t})[0].contiguous();
  std::memcpy(grad, g.data_ptr<float>(), sizeof(float) * size_t(impl_->L));
  return p.item<double>();
}

double CollisionDetectorNet::logit_and_gradient(const float* z, float* grad) const {
  torch::AutoGradMode on(true);
  const torch::Tensor t = torch::from_blob(const_cast<float*>(z), {1, impl_->L}, torch::kFloat32)
                              .clone()
                              .requires_grad_(true);
  const torch::Tensor l = impl_->evaluate_raw(t).logit.sum();
  const torch::Tensor g = torch::autograd::grad({l}, {t})[0].contiguous();
  std::memcpy(grad, g.data_ptr<float>(), sizeof(float) * size_t(impl_->L));
  return l.item<double>();
}

Eigen::VectorXf CollisionDetectorNet::logits_and_gradients(const MatrixXfR& Z, MatrixXfR& G) const {
  if (Z.cols() != impl_->L)
    throw InvalidArgument("detector: codes have " + std::to_string(Z.cols()) +
                          " columns, expected " + std::to_string(impl_->L));
  const int64_t M = Z.rows();
  Eigen::VectorXf out(M);
  G.resize(M, impl_->L);
  if (M == 0) return out;
  torch::AutoGradMode on(true);
  for (int64_t b = 0; b < M; b += kInferenceRows) {
    const int64_t n = std::min<int64_t>(kInferenceRows, M - b);
    const torch::Tensor t = torch::from_blob(const_cast<float*>(Z.row(b).data()), {n, Z.cols()}, torch::kFloat32)
                                .clone()
                                .requires_grad_(true);
    const torch::Tensor l = impl_->evaluate_raw(t).logit;
    // Each logit depends on its own row only: the gradient of the sum is the per-row gradient.
    const torch::Tensor g = torch::autograd::grad({l.sum()}, {t})[0].contiguous();
    const torch::Tensor lc = l.detach().contiguous();
    std::memcpy(out.data() + b, lc.data_ptr<float>(), sizeof(float) * size_t(n));
    std::memcpy(G.row(b).data(), g.data_ptr<float>(), sizeof(float) * size_t(n * impl_->L));
  }
  return out;
}

int CollisionDetectorNet::latent_dim() const { return impl_->L; }
int CollisionDetectorNet::z0() const { return impl_->K; }
DetectorVariant CollisionDetectorNet::variant() const { return impl_->options.variant; }
Activation CollisionDetectorNet::activation() const { return impl_->options.activation; }
const DetectorNetOptions& CollisionDetectorNet::options() const { return impl_->options; }
double CollisionDetectorNet::energy_scale() const {
  return impl_->options.pd_target == PdTarget::Depth ? impl_->scale * impl_->scale : impl_->scale;
}
double CollisionDetectorNet::depth_scale() const {
  return impl_->options.pd_target == PdTarget::Depth ? impl_->scale : std::sqrt(impl_->scale);
}
PdTarget CollisionDetectorNet::pd_target() const { return impl_->options.pd_target; }
const std::string& CollisionDetectorNet::model_fingerprint() const { return impl_->fingerprint; }
void CollisionDetectorNet::set_model_fingerprint(const std::string& fingerprint) {
  impl_->fingerprint = fingerprint;
}
double CollisionDetectorNet::rank_alpha() const { return impl_->alpha; }
bool CollisionDetectorNet::has_clearance_head() const { return impl_->has_clear(); }
int CollisionDetectorNet::contact_regions() const { return impl_->regions; }
const std::vector<std::int64_t>& CollisionDetectorNet::train_indices() const { return impl_->train_idx; }
const std::vector<std::int64_t>& CollisionDetectorNet::validation_indices() const { return impl_->val_idx; }
std::int64_t CollisionDetectorNet::trained_samples() const { return impl_->n_samples; }

namespace {

using DetImpl = CollisionDetectorNet::Impl;

// One network's records: header, normalisation, split, fingerprint, weights.
void write_records(torch::serialize::OutputArchive& ar, const DetImpl& d, int64_t format) {
  torch::Tensor meta = d.meta();
  meta[0] = format;
  ar.write("detector_meta", meta);
  ar.write("detector_reals", d.reals());
  ar.write("train_idx", torch::tensor(d.train_idx, torch::kInt64));
  ar.write("val_idx", torch::tensor(d.val_idx, torch::kInt64));
  if (!d.fingerprint.empty()) {
    const std::string& f = d.fingerprint;
    ar.write("model_fingerprint",
             torch::tensor(std::vector<int64_t>(f.begin(), f.end()), torch::kInt64));
  }
  d.write_weights(ar);
}

// Reads one network's records; `format` gets the header's format number (1: one network,
// 2: the first member of an ensemble, whose further members follow as sub-archives).
std::unique_ptr<DetImpl> read_records(torch::serialize::InputArchive& ar, const std::string& path,
                                      int expected_latent_dim, int expected_z0, int64_t& format) {
  torch::Tensor meta, reals, tr, va;
  try {
    ar.read("detector_meta", meta);
    ar.read("detector_reals", reals);
    ar.read("train_idx", tr);
    ar.read("val_idx", va);
  } catch (const c10::Error&) {
    throw ParseError(path, 0, "not an lcollision detector (no detector records)");
  }
  if (meta.dtype() != torch::kInt64 || meta.dim() != 1 || meta.numel() < 6 ||
      (meta[0].item<int64_t>() != kFormat && meta[0].item<int64_t>() != kEnsembleFormat) ||
      reals.numel() < 7 || reals.numel() > 12 || reals.numel() == 8 || reals.dim() != 1 ||
      reals.dtype() != torch::kFloat64)
    throw ParseError(path, 0, "unsupported detector format");
  const auto* m = meta.data_ptr<int64_t>();
  format = m[0];
  const int64_t n = meta.numel();
  const int L = int(m[1]), K = int(m[2]), D = int(m[3]);
  if (K < 1 || D < 1 || L != K * (1 + D) || m[4] < 0 || m[4] > 4 || m[5] < 0 || m[5] > 2)
    throw ParseError(path, 0, "damaged detector header");
  if (expected_latent_dim > 0 && L != expected_latent_dim)
    throw TopologyError(path + ": detector is for codes of latent_dim " + std::to_string(L) +
                        ", not " + std::to_string(expected_latent_dim));
  if (expected_z0 > 0 && K != expected_z0)
    throw TopologyError(path + ": detector is for z0 = " + std::to_string(K) + ", not " +
                        std::to_string(expected_z0));
  DetectorNetOptions o;
  o.variant = DetectorVariant(m[4]);
  o.activation = Activation(m[5]);
  int64_t pos = 6;
  for (auto* v : {&o.cse_hidden, &o.cp_hidden, &o.classifier_hidden}) {
    if (pos >= n) throw ParseError(path, 0, "damaged detector header");
    const int64_t c = m[pos++];
    if (c < 0 || pos + c > n) throw ParseError(path, 0, "damaged detector header");
    v->assign(m + pos, m + pos + c);
    pos += c;
  }
  if ((pos + 5 != n && pos + 6 != n && pos + 7 != n) || o.cse_hidden.empty())
    throw ParseError(path, 0, "damaged detector header");
  // pos + 6: a depth detector (session 11); pos + 7: the PD target, then the contact regions.
  if (pos + 6 == n && m[pos + 5] != int64_t(PdTarget::Depth)) throw ParseError(path, 0, "damaged detector header (PD target)");
  if (pos + 6 <= n) {
    if (m[pos + 5] != int64_t(PdTarget::Energy) && m[pos + 5] != int64_t(PdTarget::Depth))
      throw ParseError(path, 0, "damaged detector header (PD target)");
    o.pd_target = PdTarget(m[pos + 5]);
  }
  const int regions = pos + 7 == n ? int(m[pos + 6]) : 0;
  if (pos + 7 == n && (regions < 1 || regions > 4096)) throw ParseError(path, 0, "damaged detector header (contact regions)");
  // The reals: 7 or 9 (+ 2 with the clearance head) (+ 1, w_contact, with the contact head).
  const int64_t nr = reals.numel() - (regions > 0 ? 1 : 0);
  if (nr != 7 && nr != 9 && nr != 11) throw ParseError(path, 0, "unsupported detector format");
  o.epochs = int(m[pos]), o.batch = int(m[pos + 1]), o.seed = std::uint64_t(m[pos + 2]);
  o.total_abs = m[pos + 3] != 0;
  const auto* r = reals.data_ptr<double>();
  o.lr = r[2], o.train_fraction = r[3], o.w_pd = r[4], o.w_rank = r[5], o.w_entropy = r[6];
  if (reals.numel() >= 9) o.lr_final = r[7], o.weight_decay = r[8];
  if (nr == 11) {
    o.w_clear = r[9];
    if (!(o.w_clear > 0) || !(r[10] > 0) || !std::isfinite(r[10]))
      throw ParseError(path, 0, "damaged detector (clearance head)");
  }
  if (regions > 0) {
    o.w_contact = r[nr];
    if (!(o.w_contact > 0) || !std::isfinite(o.w_contact)) throw ParseError(path, 0, "damaged detector (contact head)");
  }

  auto dp = std::make_unique<DetImpl>();
  DetImpl& d = *dp;
  d.init(L, K, o, regions);
  d.n_samples = m[pos + 4];
  d.scale = r[0], d.alpha = r[1];
  if (d.has_clear()) d.clear_scale = r[10];
  if (!(d.scale > 0) || !std::isfinite(d.scale)) throw ParseError(path, 0, "damaged detector (energy scale)");
  try {
    d.read_weights(ar);
  } catch (const c10::Error& e) {
    throw ParseError(path, 0, std::string("damaged detector (") + e.what_without_backtrace() + ")");
  }
  // Optional record (detectors saved before it existed have none).
  torch::Tensor fp;
  if (ar.try_read("model_fingerprint", fp)) {
    if (fp.dtype() != torch::kInt64 || fp.dim() != 1 || fp.numel() > 64)
      throw ParseError(path, 0, "damaged detector header (model fingerprint)");
    const torch::Tensor f = fp.contiguous();
    for (int64_t i = 0; i < f.numel(); ++i) {
      const int64_t ch = f.data_ptr<int64_t>()[i];
      if (ch < 0x20 || ch > 0x7e) throw ParseError(path, 0, "damaged detector header (model fingerprint)");
      d.fingerprint.push_back(char(ch));
    }
  }
  const torch::Tensor trc = tr.to(torch::kInt64).contiguous(), vac = va.to(torch::kInt64).contiguous();
  d.train_idx.assign(trc.data_ptr<int64_t>(), trc.data_ptr<int64_t>() + trc.numel());
  d.val_idx.assign(vac.data_ptr<int64_t>(), vac.data_ptr<int64_t>() + vac.numel());
  for (const auto* v : {&d.train_idx, &d.val_idx})
    for (int64_t i : *v)
      if (i < 0 || i >= d.n_samples) throw ParseError(path, 0, "damaged detector split");
  return dp;
}

std::string member_key(size_t i) { return "ensemble_member" + std::to_string(i); }

}  // namespace

void CollisionDetectorNet::save(const std::string& path) const {
  torch::serialize::OutputArchive ar;
  const auto& members = impl_->members;
  write_records(ar, *impl_, members.empty() ? kFormat : kEnsembleFormat);
  if (!members.empty()) {
    ar.write("ensemble_size", torch::tensor({int64_t(members.size() + 1)}, torch::kInt64));
    for (size_t i = 0; i < members.size(); ++i) {
      torch::serialize::OutputArchive sub;
      write_records(sub, *members[i], kFormat);
      ar.write(member_key(i + 1), sub);
    }
  }
  atomic_save(ar, path);
}

CollisionDetectorNet CollisionDetectorNet::load(const std::string& path, int expected_latent_dim,
                                                int expected_z0) {
  if (!std::filesystem::exists(path)) throw IoError(path, "no such file");
  torch::serialize::InputArchive ar;
  nn_detail::load_archive(ar, path, "an lcollision detector");
  int64_t format = 0;
  CollisionDetectorNet net;
  net.impl_ = read_records(ar, path, expected_latent_dim, expected_z0, format);
  if (format == kEnsembleFormat) {
    torch::Tensor size;
    if (!ar.try_read("ensemble_size", size) || size.dtype() != torch::kInt64 || size.numel() != 1 ||
        size.item<int64_t>() < 2 || size.item<int64_t>() > 1024)
      throw ParseError(path, 0, "damaged detector ensemble (no member count)");
    for (int64_t i = 1; i < size.item<int64_t>(); ++i) {
      torch::serialize::InputArchive sub;
      if (!ar.try_read(member_key(size_t(i)), sub))
        throw ParseError(path, 0, "damaged detector ensemble (member " + std::to_string(i) + " missing)");
      int64_t f = 0;
      std::shared_ptr<const DetImpl> m =
          read_records(sub, path + " member " + std::to_string(i), net.impl_->L, net.impl_->K, f);
      if (f != kFormat || m->options.variant != net.impl_->options.variant)
        throw ParseError(path, 0, "damaged detector ensemble (member " + std::to_string(i) + ")");
      net.impl_->members.push_back(std::move(m));
    }
  }
  return net;
}

namespace {

// The deferral band of DetectorEvaluation. Sorted by probability, a band is a pair of tie
// boundaries i <= j: the first i samples are answered free, the samples from j on colliding,
// [i, j) go to the exact detector. Errors are the colliding samples below i (fn) and the free
// ones from j on (fp). For every i within the fn budget, the smallest j within the error
// budget is found by binary search (fp(j) does not increase with j); the band with the
// fewest deferred samples wins (the first such i on ties).
void deferral_band(const Eigen::VectorXf& prob, const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& y,
                   double fn_target, double accuracy, double confidence, DetectorEvaluation& ev) {
  const auto n = static_cast<size_t>(prob.size());
  ev.defer_accuracy = accuracy;
  ev.defer_confidence = confidence;
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), size_t(0));
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return prob[Eigen::Index(a)] < prob[Eigen::Index(b)]; });
  // Tie boundaries: positions k where k == 0, k == n or the probability changes.
  std::vector<size_t> cut{0};
  for (size_t k = 1; k < n; ++k)
    if (prob[Eigen::Index(order[k])] != prob[Eigen::Index(order[k - 1])]) cut.push_back(k);
  if (n > 0) cut.push_back(n);
  // pos_below[c]: colliding samples before cut c; neg_from[c]: free samples from cut c on.
  std::vector<std::int64_t> pos_below(cut.size(), 0), neg_from(cut.size(), 0);
  std::int64_t P = 0;
  for (size_t k = 0; k < n; ++k) P += y[Eigen::Index(order[k])] != 0;
  const std::int64_t N = std::int64_t(n) - P;
  std::int64_t pos = 0;
  for (size_t c = 0, k = 0; c < cut.size(); ++c) {
    for (; k < cut[c]; ++k) pos += y[Eigen::Index(order[k])] != 0;
    pos_below[c] = pos;
    neg_from[c] = N - (std::int64_t(cut[c]) - pos);
  }
  const std::int64_t fn_budget = error_budget(P, fn_target, confidence);
  const std::int64_t err_budget = error_budget(std::int64_t(n), 1.0 - accuracy, confidence);
  size_t best_i = 0, best_j = cut.size() - 1;  // defer everything
  for (size_t i = 0; i < cut.size(); ++i) {
    if (pos_below[i] > fn_budget || pos_below[i] > err_budget) break;  // pos_below grows with i
    const std::int64_t fp_budget = err_budget - pos_below[i];
    // Smallest cut j >= i with neg_from[j] <= fp_budget.
    size_t lo = i, hi = cut.size() - 1;
    if (neg_from[hi] > fp_budget) continue;  // cannot happen (neg_from at n is 0)
    while (lo < hi) {
      const size_t mid = (lo + hi) / 2;
      if (neg_from[mid] <= fp_budget) hi = mid; else lo = mid + 1;
    }
    if (cut[lo] - cut[i] < cut[best_j] - cut[best_i]) best_i = i, best_j = lo;
  }
  const double inf = std::numeric_limits<double>::infinity();
  ev.defer_lo = cut[best_i] < n ? double(prob[Eigen::Index(order[cut[best_i]])]) : inf;
  ev.defer_hi = cut[best_j] < n ? double(prob[Eigen::Index(order[cut[best_j]])]) : inf;
  // The band's figures, counted as any band applied elsewhere is (the same fn and fp as
  // pos_below[best_i] and neg_from[best_j], since ties are never split).
  const DeferralOutcome o = apply_deferral_band(prob, y, ev.defer_lo, ev.defer_hi);
  ev.defer_share = o.share;
  ev.defer_classify = o.classify;
  ev.defer_fp_rate = o.fp_rate;
  ev.defer_fn_rate = o.fn_rate;
}

}  // namespace

std::int64_t error_budget(std::int64_t n, double rate, double confidence) {
  if (!(rate >= 0 && rate <= 1)) throw InvalidArgument("error_budget: rate must be in [0, 1]");
  if (!(confidence == 0 || (confidence >= 0.5 && confidence < 1)))
    throw InvalidArgument("the deferral band's confidence level (--defer-confidence) must be 0 or in [0.5, 1), got " +
                          std::to_string(confidence));
  if (n <= 0) return 0;
  if (confidence == 0) return std::min(n, static_cast<std::int64_t>(std::floor(rate * double(n) + 1e-9)));
  // z: the standard normal C-quantile, by bisection on 0.5 erfc(-z / sqrt 2) = C.
  double zl = -10, zh = 10;
  for (int it = 0; it < 200; ++it) {
    const double zm = 0.5 * (zl + zh);
    (0.5 * std::erfc(-zm / std::sqrt(2.0)) < confidence ? zl : zh) = zm;
  }
  const double z = 0.5 * (zl + zh), z2 = z * z, nn = double(n);
  auto upper = [&](std::int64_t k) {  // Wilson score upper bound of k / n
    const double p = double(k) / nn;
    return (p + z2 / (2 * nn) + z * std::sqrt(std::max(0.0, p * (1 - p) / nn + z2 / (4 * nn * nn)))) / (1 + z2 / nn);
  };
  if (upper(0) > rate) return 0;  // even no error is not enough evidence: the caller's band defers more
  std::int64_t lo = 0, hi = n;    // upper(lo) <= rate; find the largest such k (upper grows with k)
  while (lo < hi) {
    const std::int64_t mid = lo + (hi - lo + 1) / 2;
    if (upper(mid) <= rate) lo = mid; else hi = mid - 1;
  }
  return lo;
}

DeferralOutcome apply_deferral_band(const Eigen::VectorXf& prob,
                                    const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& colliding,
                                    double lo, double hi) {
  if (colliding.size() != prob.size())
    throw InvalidArgument("deferral band: " + std::to_string(prob.size()) + " probabilities but " +
                          std::to_string(colliding.size()) + " labels");
  if (!(lo >= 0 && lo <= hi))
    throw InvalidArgument("deferral band: need 0 <= lo <= hi, got [" + std::to_string(lo) + ", " +
                          std::to_string(hi) + ")");
  DeferralOutcome o;
  o.lo = lo;
  o.hi = hi;
  o.samples = prob.size();
  for (Eigen::Index r = 0; r < prob.size(); ++r) {
    const double q = prob[r];
    const bool truth = colliding[r] != 0;
    o.colliding += truth;
    if (q < lo) o.fn += truth;
    else if (q >= hi) o.fp += !truth;
    else ++o.deferred;
  }
  const std::int64_t M = o.samples, P = o.colliding, N = M - P;
  o.share = M ? double(o.deferred) / double(M) : 0.0;
  o.classify = M ? 1.0 - double(o.fp + o.fn) / double(M) : 0.0;
  // A rate of an absent class is undefined (NaN, written as null), not 0: a file of colliding
  // samples only says nothing about false positives.
  const double undefined = std::numeric_limits<double>::quiet_NaN();
  o.fp_rate = N > 0 ? double(o.fp) / double(N) : undefined;
  o.fn_rate = P > 0 ? double(o.fn) / double(P) : undefined;
  return o;
}

ContactTypeStats contact_type_stats(const MatrixXfR& prob,
                                    const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic,
                                                        Eigen::RowMajor>& contacts,
                                    int regions, double threshold) {
  if (regions < 1) throw InvalidArgument("contact type stats: R must be >= 1, got " + std::to_string(regions));
  const int T = contact_types(regions);
  if (prob.cols() != T || contacts.cols() != contact_row_bytes(regions) || contacts.rows() != prob.rows())
    throw InvalidArgument("contact type stats: " + std::to_string(prob.rows()) + " x " + std::to_string(prob.cols()) +
                          " probabilities and " + std::to_string(contacts.rows()) + " x " +
                          std::to_string(contacts.cols()) + " contact bytes for R = " + std::to_string(regions) +
                          " (expected M x " + std::to_string(T) + " and M x " +
                          std::to_string(contact_row_bytes(regions)) + ")");
  if (!(threshold >= 0 && threshold <= 1))
    throw InvalidArgument("contact type stats: threshold " + std::to_string(threshold) + " outside [0, 1]");
  ContactTypeStats st;
  st.regions = regions;
  st.samples = prob.rows();
  st.positives.assign(size_t(T), 0);
  st.predicted.assign(size_t(T), 0);
  st.hits.assign(size_t(T), 0);
  std::int64_t exact = 0, with_types = 0, exact_with_types = 0;
  for (Eigen::Index r = 0; r < prob.rows(); ++r) {
    const std::uint8_t* row = contacts.row(r).data();
    bool same = true, any = false;
    for (int t = 0; t < T; ++t) {
      const bool y = contact_bit(row, t), p = double(prob(r, t)) >= threshold;
      st.positives[size_t(t)] += y;
      st.predicted[size_t(t)] += p;
      st.hits[size_t(t)] += y && p;
      same = same && y == p;
      any = any || y;
    }
    exact += same;
    with_types += any;
    exact_with_types += same && any;
  }
  std::int64_t pos = 0, pred = 0, hit = 0;
  for (int t = 0; t < T; ++t) {
    pos += st.positives[size_t(t)], pred += st.predicted[size_t(t)], hit += st.hits[size_t(t)];
    st.types_present += st.positives[size_t(t)] > 0;
  }
  if (pos > 0) st.recall = double(hit) / double(pos);
  if (pred > 0) st.precision = double(hit) / double(pred);
  if (st.samples > 0) st.exact_sets = double(exact) / double(st.samples);
  if (with_types > 0) st.exact_sets_colliding = double(exact_with_types) / double(with_types);
  return st;
}

MissProfile miss_profile(const Eigen::VectorXf& prob,
                         const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& colliding,
                         const Eigen::VectorXd& energy, const Eigen::VectorXi& pairs, double threshold,
                         int bins) {
  const Eigen::Index n = prob.size();
  if (colliding.size() != n || energy.size() != n || pairs.size() != n)
    throw InvalidArgument("miss profile: " + std::to_string(n) + " probabilities, " +
                          std::to_string(colliding.size()) + " labels, " + std::to_string(energy.size()) +
                          " energies and " + std::to_string(pairs.size()) + " pair counts");
  if (bins < 1) throw InvalidArgument("miss profile: bins must be >= 1, got " + std::to_string(bins));
  std::vector<Eigen::Index> pos;
  for (Eigen::Index r = 0; r < n; ++r) {
    if (!colliding[r]) continue;
    if (!(energy[r] >= 0) || !std::isfinite(energy[r]))
      throw InvalidArgument("miss profile: sample " + std::to_string(r) + " collides with energy " +
                            std::to_string(energy[r]));
    pos.push_back(r);
  }
  MissProfile m;
  const auto P = std::int64_t(pos.size());
  m.colliding = P;
  if (P == 0) return m;
  std::stable_sort(pos.begin(), pos.end(), [&](Eigen::Index a, Eigen::Index b) { return energy[a] < energy[b]; });
  const auto median = [](std::vector<double> v) {
    if (v.empty()) return double(NAN);
    const size_t h = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(h), v.end());
    if (v.size() % 2) return v[h];
    const double hi = v[h];
    return 0.5 * (*std::max_element(v.begin(), v.begin() + std::ptrdiff_t(h)) + hi);
  };
  std::vector<double> depth, missed_depth;
  std::int64_t single = 0;
  for (int b = 0; b < bins; ++b) {
    const std::int64_t a = b * P / bins, e = (b + 1) * P / bins;
    if (a == e) continue;
    EnergyBin g;
    g.energy_lo = energy[pos[size_t(a)]];
    g.energy_hi = energy[pos[size_t(e - 1)]];
    for (std::int64_t k = a; k < e; ++k) {
      const Eigen::Index r = pos[size_t(k)];
      const double d = std::sqrt(energy[r]);
      depth.push_back(d);
      ++g.colliding;
      if (double(prob[r]) < threshold) {
        ++g.missed;
        missed_depth.push_back(d);
        single += pairs[r] == 1;
      }
    }
    g.fn_rate = double(g.missed) / double(g.colliding);
    m.missed += g.missed;
    m.bins.push_back(g);
  }
  m.depth_median = median(depth);
  if (!missed_depth.empty()) {
    m.missed_depth_median = median(missed_depth);
    m.missed_depth_max = *std::max_element(missed_depth.begin(), missed_depth.end());
    m.missed_single_pair = double(single) / double(missed_depth.size());
  }
  return m;
}

void classification_metrics(const Eigen::VectorXf& prob,
                            const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>& colliding,
                            double threshold, double fn_target, DetectorEvaluation& ev,
                            double defer_accuracy, double defer_confidence) {
  const Eigen::Index n = prob.size();
  if (colliding.size() != n)
    throw InvalidArgument("evaluate: " + std::to_string(n) + " probabilities but " +
                          std::to_string(colliding.size()) + " labels");
  if (!(threshold >= 0 && threshold <= 1) || !(fn_target >= 0 && fn_target <= 1))
    throw InvalidArgument("evaluate: threshold and fn target must be in [0, 1]");
  if (!(defer_accuracy >= 0 && defer_accuracy <= 1))
    throw InvalidArgument("evaluate: the deferral accuracy target must be in [0, 1]");
  deferral_band(prob, colliding, fn_target, defer_accuracy, defer_confidence, ev);
  ev.threshold = threshold;
  ev.fn_target = fn_target;
  ev.confusion = {};
  for (Eigen::Index r = 0; r < n; ++r)
    ++ev.confusion[size_t(colliding[r] != 0)][size_t(double(prob[r]) >= threshold)];
  const auto& c = ev.confusion;
  const double tn = double(c[0][0]), fp = double(c[0][1]), fn = double(c[1][0]), tp = double(c[1][1]);
  const double P = fn + tp, N = tn + fp;
  ev.classify = n ? (tn + tp) / double(n) : 0.0;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  ev.fp_rate = N > 0 ? fp / N : nan;  // undefined for an absent class (null in JSON)
  ev.fn_rate = P > 0 ? fn / P : nan;
  ev.collision_share = n ? P / double(n) : 0.0;
  if (P == 0 || N == 0) {
    ev.auc = ev.fn_target_threshold = ev.fn_target_fp_rate = ev.fn_target_classify = nan;
    return;
  }
  // AUC by the rank sum of the colliding samples (average ranks over ties).
  std::vector<Eigen::Index> order(static_cast<size_t>(n));
  std::iota(order.begin(), order.end(), Eigen::Index(0));
  std::sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return prob[a] < prob[b]; });
  double rank_sum = 0;
  for (size_t a = 0; a < order.size();) {
    size_t b = a;
    while (b < order.size() && prob[order[b]] == prob[order[a]]) ++b;
    const double mean_rank = 0.5 * double(a + 1 + b);  // ranks a+1 .. b
    for (size_t k = a; k < b; ++k)
      if (colliding[order[k]]) rank_sum += mean_rank;
    a = b;
  }
  ev.auc = (rank_sum - P * (P + 1) / 2) / (P * N);
  // The operating point: at most floor(fn_target P) collisions below the threshold, i.e. the
  // threshold is the (P - m)-th largest probability of a colliding sample.
  std::vector<float> pos;
  pos.reserve(size_t(P));
  for (Eigen::Index r = 0; r < n; ++r)
    if (colliding[r]) pos.push_back(prob[r]);
  std::sort(pos.begin(), pos.end(), std::greater<float>());
  const auto m = static_cast<size_t>(std::floor(fn_target * P + 1e-9));
  const double t = m >= pos.size() ? 1.0 : double(pos[pos.size() - 1 - m]);
  double fpt = 0, tpt = 0;
  for (Eigen::Index r = 0; r < n; ++r)
    if (double(prob[r]) >= t) (colliding[r] ? tpt : fpt) += 1;
  ev.fn_target_threshold = t;
  ev.fn_target_fp_rate = fpt / N;
  ev.fn_target_classify = (tpt + (N - fpt)) / double(n);
}

namespace {
DetectorEvaluation evaluate_rows(const CollisionDetectorNet& net, const LabelledSamples& s,
                                 const std::vector<std::int64_t>& idx,
                                 const EvaluateOptions& options) {
  const int L = net.latent_dim(), K = net.z0();
  check_samples(s, L, K, "evaluate");
  const int64_t M = s.size();
  for (int64_t i : idx)
    if (i < 0 || i >= M)
      throw InvalidArgument("evaluate: sample index " + std::to_string(i) + " out of range (" +
                            std::to_string(M) + " samples)");
  const int64_t n = int64_t(idx.size());
  DetectorEvaluation ev;
  ev.samples = n;
  if (n == 0) {
    if (options.defer_band)
      ev.defer_applied = apply_deferral_band(Eigen::VectorXf(), Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>(),
                                             (*options.defer_band)[0], (*options.defer_band)[1]);
    return ev;
  }
  MatrixXfR Z(n, L);
  for (int64_t r = 0; r < n; ++r) Z.row(r) = s.zall.row(idx[size_t(r)]);
  const DetectorPrediction pr = net.predict(Z);  // in blocks of kInferenceRows inside
  const double scale = net.energy_scale();
  double se = 0, sd = 0;
  Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1> y(n);
  for (int64_t r = 0; r < n; ++r) {
    const int64_t i = idx[size_t(r)];
    const double d = pr.energy[r] - s.energy[i];
    se += d * d;
    for (Eigen::Index k = 0; k < pr.domain_energy.cols(); ++k) {
      const double dk = (double(pr.domain_energy(r, k)) - double(s.domain_energy(i, k))) / scale;
      sd += dk * dk;
    }
    y[r] = s.colliding[i] != 0;
  }
  ev.mse = se / double(n);
  ev.mse_norm = ev.mse / (scale * scale);
  ev.domain_mse_norm = pr.domain_energy.cols() ? sd / double(n * K) : 0.0;
  classification_metrics(pr.probability, y, options.threshold, options.fn_target, ev, options.defer_accuracy,
                         options.defer_confidence);
  if (options.defer_band)
    ev.defer_applied = apply_deferral_band(pr.probability, y, (*options.defer_band)[0], (*options.defer_band)[1]);
  {
    Eigen::VectorXd e(n);
    Eigen::VectorXi np(n);
    for (int64_t r = 0; r < n; ++r) e[r] = s.energy[idx[size_t(r)]], np[r] = s.pairs[idx[size_t(r)]];
    ev.misses = miss_profile(pr.probability, y, e, np, options.threshold, 4);
  }
  if (net.contact_regions() > 0 && s.contact_regions == net.contact_regions() &&
      pr.contact_probability.rows() == n) {
    Eigen::Matrix<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> c(n, s.contacts.cols());
    for (int64_t r = 0; r < n; ++r) c.row(r) = s.contacts.row(idx[size_t(r)]);
    ev.contact_types = contact_type_stats(pr.contact_probability, c, net.contact_regions(), options.threshold);
  }
  // Ranking on 4 rounds of random pairings (fixed seed: the figure depends on the data only).
  std::mt19937_64 rng(0x5EEDull);
  std::vector<int64_t> perm(static_cast<size_t>(n));
  double hinge = 0;
  int64_t good = 0, pairs = 0;
  for (int round = 0; round < 4; ++round) {
    std::iota(perm.begin(), perm.end(), int64_t(0));
    std::shuffle(perm.begin(), perm.end(), rng);
    for (int64_t r = 0; r < n; ++r) {
      const int64_t q = perm[size_t(r)];
      const double de = s.energy[idx[size_t(q)]] - s.energy[idx[size_t(r)]];
      if (de == 0) continue;
      // Depth targets rank in their own unit (sqrt of the predicted energies, monotone in
      // them: rank_accuracy is the same either way).
      const double ds = net.pd_target() == PdTarget::Depth
                            ? (std::sqrt(std::max(pr.energy[q], 0.0)) - std::sqrt(std::max(pr.energy[r], 0.0))) / net.depth_scale()
                            : (pr.energy[q] - pr.energy[r]) / scale;
      const double sg = de > 0 ? 1.0 : -1.0;
      hinge += std::max(0.0, net.rank_alpha() - sg * ds);
      good += sg * ds > 0;
      ++pairs;
    }
  }
  ev.rank_pairs = pairs;
  ev.rank = pairs ? hinge / double(pairs) : 0.0;
  ev.rank_accuracy = pairs ? double(good) / double(pairs) : 0.0;
  return ev;
}
}  // namespace

DetectorEvaluation evaluate(const CollisionDetectorNet& net, const LabelledSamples& s,
                            const EvaluateOptions& options) {
  std::vector<int64_t> idx(size_t(s.size()));
  std::iota(idx.begin(), idx.end(), int64_t(0));
  return evaluate_rows(net, s, idx, options);
}

DetectorEvaluation evaluate(const CollisionDetectorNet& net, const LabelledSamples& s,
                            const std::vector<std::int64_t>& indices,
                            const EvaluateOptions& options) {
  if (indices.empty())
    throw InvalidArgument("evaluate: an empty list of sample indices (" + std::to_string(s.size()) +
                          " samples; a detector trained with train_fraction 1 has no validation split)");
  return evaluate_rows(net, s, indices, options);
}

std::optional<DetectorEvaluation> evaluate_validation(const CollisionDetectorNet& net,
                                                      const LabelledSamples& samples,
                                                      const EvaluateOptions& options) {
  if (net.validation_indices().empty()) return std::nullopt;
  return evaluate(net, samples, net.validation_indices(), options);
}

namespace {
std::int64_t network_flops(const CollisionDetectorNet::Impl& d) {
  std::int64_t f = 0;
  for (const auto* ws : {&d.cse_w, &d.cp_w, &d.cls_w})
    for (const torch::Tensor& w : *ws) f += 2 * w.numel();  // [in, out] or [K, in, out]
  if (d.nd()) f += 2 * d.nd_w.numel();
  if (d.has_clear()) f += 2 * d.cl_w.numel();
  if (d.has_contact()) f += 2 * d.ct_w.numel();
  return f;
}
}  // namespace

std::int64_t CollisionDetectorNet::flops_per_sample() const {
  std::int64_t f = network_flops(*impl_);
  for (const auto& m : impl_->members) f += network_flops(*m);
  return f;
}

int CollisionDetectorNet::ensemble_size() const { return int(impl_->members.size()) + 1; }

CollisionDetectorNet CollisionDetectorNet::ensemble(std::vector<CollisionDetectorNet> nets) {
  if (nets.size() < 2) throw InvalidArgument("ensemble: need at least 2 detectors, got " + std::to_string(nets.size()));
  CollisionDetectorNet out = std::move(nets[0]);
  Impl& first = *out.impl_;
  auto add = [&](std::shared_ptr<const Impl> m, size_t i) {
    if (m->L != first.L || m->K != first.K)
      throw TopologyError("ensemble: detector " + std::to_string(i) + " is for latent_dim " +
                          std::to_string(m->L) + " / z0 " + std::to_string(m->K) + ", the first for " +
                          std::to_string(first.L) + " / " + std::to_string(first.K));
    if (m->options.variant != first.options.variant)
      throw InvalidArgument("ensemble: detector " + std::to_string(i) + " is variant " +
                            to_string(m->options.variant) + ", the first " + to_string(first.options.variant));
    if (m->options.pd_target != first.options.pd_target)
      throw InvalidArgument("ensemble: detector " + std::to_string(i) + " regresses " +
                            to_string(m->options.pd_target) + ", the first " + to_string(first.options.pd_target));
    if (m->fingerprint != first.fingerprint)
      throw InvalidArgument("ensemble: detector " + std::to_string(i) + " was trained for another model (fingerprint '" +
                            m->fingerprint + "' vs '" + first.fingerprint + "')");
    first.members.push_back(std::move(m));
  };
  for (size_t i = 1; i < nets.size(); ++i) {
    Impl& n = *nets[i].impl_;
    std::vector<std::shared_ptr<const Impl>> inner = std::move(n.members);  // ensembles flatten
    n.members.clear();
    add(std::shared_ptr<const Impl>(std::move(nets[i].impl_)), i);
    for (auto& m : inner) add(std::move(m), i);
  }
  return out;
}

double measure_sgemm_gflops(int n, int repeats) {
  torch::NoGradGuard ng;
  const torch::Tensor a = torch::rand({n, n}), b = torch::rand({n, n});
  torch::Tensor c = torch::mm(a, b);  // warm-up
  double best = INFINITY;
  for (int r = 0; r < std::max(1, repeats); ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    torch::mm_out(c, a, b);
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return 2.0 * double(n) * n * n / best / 1e9;
}

void set_detector_threads(int n) {
  set_torch_threads(n);
}

}  // namespace lcol
