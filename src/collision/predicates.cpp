#include "collision/predicates.h"

#include <gmpxx.h>

#include <atomic>

namespace lcol {

namespace {
std::atomic<long long> g_fallbacks{0};

int sign_of(const mpq_class& x) { return sgn(x); }
}  // namespace

long long exact_fallback_count() { return g_fallbacks.load(std::memory_order_relaxed); }

namespace detail {

int orient3d_exact(const double* a, const double* b, const double* c, const double* d) {
  g_fallbacks.fetch_add(1, std::memory_order_relaxed);
  // Every double is a rational number, so this is the exact determinant.
  mpq_class ba[3], ca[3], da[3];
  for (int i = 0; i < 3; ++i) {
    mpq_class ai(a[i]);
    ba[i] = mpq_class(b[i]) - ai;
    ca[i] = mpq_class(c[i]) - ai;
    da[i] = mpq_class(d[i]) - ai;
  }
  // ((b-a) x (c-a)) . (d-a)
  mpq_class nx = ba[1] * ca[2] - ba[2] * ca[1];
  mpq_class ny = ba[2] * ca[0] - ba[0] * ca[2];
  mpq_class nz = ba[0] * ca[1] - ba[1] * ca[0];
  mpq_class det = nx * da[0] + ny * da[1] + nz * da[2];
  return sign_of(det);
}

int orient2d_exact(double ax, double ay, double bx, double by, double cx, double cy) {
  g_fallbacks.fetch_add(1, std::memory_order_relaxed);
  mpq_class max(ax), may(ay), mbx(bx), mby(by), mcx(cx), mcy(cy);
  mpq_class det = (mbx - max) * (mcy - may) - (mby - may) * (mcx - max);
  return sign_of(det);
}

}  // namespace detail
}  // namespace lcol
