#include "response/sequence.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "mesh/errors.h"
#include "mesh/stats.h"
#include "response/keep_detail.h"

namespace lcol {

namespace {
double mean_norm(const Vertices& d) { return d.rows() > 0 ? d.rowwise().norm().mean() : 0.0; }
}  // namespace

void SequenceMotion::add(const Vertices& in, const Vertices& out) {
  if (in.rows() != out.rows())
    throw InvalidArgument("sequence: frame " + std::to_string(frames_) + " has " + std::to_string(in.rows()) +
                          " input and " + std::to_string(out.rows()) + " answer vertices");
  if (frames_ > 0 && in.rows() != in1_.rows())
    throw InvalidArgument("sequence: frame " + std::to_string(frames_) + " has " + std::to_string(in.rows()) +
                          " vertices, the earlier frames " + std::to_string(in1_.rows()));
  Vertices C = out - in;
  corrections_.push_back(mean_norm(C));
  if (frames_ >= 1) jumps_.push_back(mean_norm(C - c1_));
  c1_ = std::move(C);
  if (frames_ >= 2) {
    acc_in_.push_back(mean_norm(in - 2 * in1_ + in2_));
    acc_out_.push_back(mean_norm(out - 2 * out1_ + out2_));
  }
  in2_ = std::move(in1_);
  out2_ = std::move(out1_);
  in1_ = in;
  out1_ = out;
  ++frames_;
}

SequenceMotion::Summary SequenceMotion::summary() const {
  Summary s;
  s.frames = frames_;
  s.jump_mean = mean(jumps_);
  s.jump_median = median(jumps_);
  if (!jumps_.empty()) {
    const auto it = std::max_element(jumps_.begin(), jumps_.end());
    s.jump_max = *it;
    s.jump_max_frame = int(it - jumps_.begin()) + 1;
  }
  s.acceleration_in = mean(acc_in_);
  s.acceleration_out = mean(acc_out_);
  return s;
}

SmoothedSequence smooth_corrections(const SelfCollisionDetector& exact, const std::vector<Vertices>& inputs,
                                    const std::vector<Vertices>& answers, const std::vector<bool>& certified,
                                    const SmoothOptions& options) {
  const size_t T = inputs.size();
  if (answers.size() != T || certified.size() != T)
    throw InvalidArgument("smooth_corrections: " + std::to_string(T) + " inputs, " + std::to_string(answers.size()) +
                          " answers and " + std::to_string(certified.size()) + " certified flags (expected one each per frame)");
  if (!std::isfinite(options.sigma) || options.sigma <= 0)
    throw InvalidArgument("smooth_corrections: sigma must be a finite number of frames > 0, got " +
                          std::to_string(options.sigma));
  if (options.passes < 1)
    throw InvalidArgument("smooth_corrections: passes must be >= 1, got " + std::to_string(options.passes));
  if (options.release_rechecks < 0)
    throw InvalidArgument("smooth_corrections: release_rechecks must be >= 0, got " +
                          std::to_string(options.release_rechecks));
  if (!(options.min_change >= 0) || !std::isfinite(options.min_change))
    throw InvalidArgument("smooth_corrections: min_change must be a finite number >= 0, got " +
                          std::to_string(options.min_change));
  if (options.shares.empty()) throw InvalidArgument("smooth_corrections: no shares to try");
  for (double a : options.shares)
    if (!(a > 0 && a <= 1))
      throw InvalidArgument("smooth_corrections: every share must be in (0, 1], got " + std::to_string(a));
  const int nv = exact.num_vertices();
  for (size_t t = 0; t < T; ++t)
    if (inputs[t].rows() != nv || answers[t].rows() != nv)
      throw InvalidArgument("smooth_corrections: frame " + std::to_string(t) + " has " +
                            std::to_string(inputs[t].rows()) + " input and " + std::to_string(answers[t].rows()) +
                            " answer vertices, expected " + std::to_string(nv) + " x 3");

  // The window's half width, at most the frames there are (a wider one adds nothing).
  const int r = int(std::min(std::ceil(3 * options.sigma), double(std::max<size_t>(T, 1))));
  std::vector<double> g(size_t(2 * r + 1));
  for (int k = -r; k <= r; ++k) g[size_t(k + r)] = std::exp(-0.5 * (k / options.sigma) * (k / options.sigma));

  // The smallest change made (mesh units): min_change of inputs[0]'s bounding-box diagonal.
  const double tiny = T > 0 && nv > 0
                          ? options.min_change * (inputs[0].colwise().maxCoeff() - inputs[0].colwise().minCoeff()).norm()
                          : 0.0;
  // A: the answers so far; a pass computes every frame's S_t from the corrections A - I before it.
  std::vector<Vertices> A = answers;
  const VertexAdjacency adjacency =
      options.release_rechecks > 0 ? vertex_vertex_adjacency(exact.faces(), nv) : VertexAdjacency{};
  SmoothedSequence out;
  out.exact_checks.assign(T, 0);
  for (int pass = 0; pass < options.passes; ++pass) {
    std::vector<Vertices> C(T);
    tbb::parallel_for(size_t(0), T, [&](size_t t) { C[t] = A[t] - inputs[t]; });
    std::vector<Vertices> next(T);  // the frames changed in this pass (empty: unchanged)
    tbb::parallel_for(size_t(0), T, [&](size_t t) {
      if (!certified[t]) return;
      const long lo = std::max(0L, long(t) - r), hi = std::min(long(T) - 1, long(t) + r);
      Vertices S = Vertices::Zero(nv, 3);
      double wsum = 0;
      for (long u = lo; u <= hi; ++u) {
        const double w = g[size_t(u - long(t) + r)];
        S += w * C[size_t(u)];
        wsum += w;
      }
      S /= wsum;
      const Vertices D = S - C[t];
      if (D.rowwise().norm().maxCoeff() <= tiny) return;
      size_t first_share = 0;
      if (options.release_rechecks > 0) {
        // The full change, then released around the faces where it collides (keep_detail.h).
        const DetailAnswer d = keep_input_detail(exact, exact.faces(), adjacency, Vertices(inputs[t] + S), A[t],
                                                 A[t], options.release_rechecks);
        out.exact_checks[t] += d.exact_checks;
        if (d.found && d.detail > 0) {  // some of the change kept (detail 0: all of it released)
          next[t] = d.mesh;
          return;
        }
        while (first_share < options.shares.size() && options.shares[first_share] == 1) ++first_share;
      }
      for (size_t k = first_share; k < options.shares.size(); ++k) {
        Vertices M = inputs[t] + (C[t] + options.shares[k] * D);
        ++out.exact_checks[t];
        if (!exact.collides(M)) {
          next[t] = std::move(M);
          return;
        }
      }
    });
    for (size_t t = 0; t < T; ++t)
      if (next[t].rows() > 0) A[t] = std::move(next[t]);
  }
  // Every answer is a mesh as it was checked (or the one given).
  out.answers = std::move(A);
  out.changed.assign(T, 0);
  for (size_t t = 0; t < T; ++t) {
    out.changed[t] = (out.answers[t].array() != answers[t].array()).any();
    out.frames_changed += out.changed[t];
    out.total_checks += out.exact_checks[t];
  }
  return out;
}

}  // namespace lcol
