// Synthetic labelled samples for the detector tests (header-only): codes uniform in [-1, 1]^L,
// L = K (1 + D), D = 2; domain k collides when a_k = w_k . (Z0[k], Z_k[0], Z_k[1]) + b > 0
// and its energy is unit * max(0, a_k)^2 (tiny raw numbers, like energies in metres^2).
#pragma once
#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <random>

#include "data/samples.h"

namespace lcol::test {

inline LabelledSamples synthetic_samples(int M, std::uint64_t seed, int K,
                                         const std::function<std::array<double, 3>(int k)>& w,
                                         double b = -0.6, double unit = 1e-5) {
  const int D = 2, L = K * (1 + D);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  LabelledSamples s;
  s.zall.resize(M, L);
  s.domain_energy.resize(M, K);
  s.energy.resize(M);
  s.pairs.resize(M);
  s.colliding.resize(M);
  for (int i = 0; i < M; ++i) {
    for (int j = 0; j < L; ++j) s.zall(i, j) = u(rng);
    double tot = 0;
    for (int k = 0; k < K; ++k) {
      const std::array<double, 3> wk = w(k);
      const double a = wk[0] * s.zall(i, k) + wk[1] * s.zall(i, K + D * k) +
                       wk[2] * s.zall(i, K + D * k + 1) + b;
      const double e = unit * std::max(0.0, a) * std::max(0.0, a);
      s.domain_energy(i, k) = float(e);
      tot += double(float(e));
    }
    s.energy[i] = tot;
    s.pairs[i] = tot > 0 ? 1 : 0;
    s.colliding[i] = tot > 0;
  }
  return s;
}

}  // namespace lcol::test
