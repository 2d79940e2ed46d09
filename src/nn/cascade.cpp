// The learned detector with an exact fallback (see cascade.h).
#include "nn/cascade.h"

#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <chrono>
#include <string>
#include <vector>

#include "mesh/errors.h"

namespace lcol {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }
}  // namespace

CascadeDetector::CascadeDetector(const CollisionDetectorNet& net, const PoseSpace& space,
                                 const CascadeOptions& options)
    : net_(&net), space_(&space), options_(options), exact_(space.faces(), space.reference()) {
  if (!(options.lo >= 0 && options.lo <= options.hi))
    throw InvalidArgument("cascade: need 0 <= lo <= hi, got [" + std::to_string(options.lo) + ", " +
                          std::to_string(options.hi) + ")");
  if (options.threads < 1) throw InvalidArgument("cascade: threads must be >= 1");
  if (net.latent_dim() != space.latent_dim() || net.z0() != space.embedding().z0())
    throw TopologyError("cascade: the detector is for codes of " + std::to_string(net.latent_dim()) +
                        " coordinates and " + std::to_string(net.z0()) + " domains, the pose space has " +
                        std::to_string(space.latent_dim()) + " and " + std::to_string(space.embedding().z0()));
}

CascadeResult CascadeDetector::detect(const MatrixXfR& Z) const {
  if (Z.cols() != space_->latent_dim())
    throw InvalidArgument("cascade: codes have " + std::to_string(Z.cols()) + " columns, expected " +
                          std::to_string(space_->latent_dim()));
  const Eigen::Index M = Z.rows();
  CascadeResult r;
  auto t0 = Clock::now();
  r.probability = net_->probabilities(Z);
  r.network_seconds = since(t0);
  r.colliding.setZero(M);
  r.deferred.setZero(M);
  std::vector<Eigen::Index> ask;
  for (Eigen::Index i = 0; i < M; ++i) {
    const double p = r.probability[i];
    if (p < options_.lo) continue;  // free (apply_deferral_band's rule)
    if (p >= options_.hi) {
      r.colliding[i] = 1;
      continue;
    }
    r.deferred[i] = 1;
    ask.push_back(i);
  }
  r.deferred_count = std::int64_t(ask.size());
  t0 = Clock::now();
  auto check = [&](size_t k) {
    const Eigen::Index i = ask[k];
    r.colliding[i] = exact_.collides(space_->decode_one(Z.row(i).data())) ? 1 : 0;
  };
  if (options_.threads > 1 && ask.size() > 1) {
    tbb::task_arena arena(options_.threads);
    arena.execute([&] { tbb::parallel_for(size_t(0), ask.size(), check); });
  } else {
    for (size_t k = 0; k < ask.size(); ++k) check(k);
  }
  r.exact_seconds = since(t0);
  return r;
}

}  // namespace lcol
