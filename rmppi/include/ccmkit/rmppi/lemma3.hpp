#pragma once
// Helpers for the inputs of Lemma 3 (the free-energy growth bound, settings.hpp: Lemma3Settings).

#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>

#include "ccmkit/systems/config.hpp"

namespace ccmkit::rmppi {

/// Empirical Lipschitz constant of a scalar function f on the box [lo, hi]: the largest
/// |f(a) - f(b)| / ||a - b|| over `pairs` random pairs, half of them at distance ~ `local_scale`
/// times the box size (to catch steep walls). This is a LOWER estimate of the true constant;
/// use an analytic bound where one exists (CircleCost::robust_lipschitz_bound).
template <class S, int N, class F>
S estimate_lipschitz(const F& f, const Vec<S, N>& lo, const Vec<S, N>& hi, int pairs = 20000, std::uint64_t seed = 0,
                     S local_scale = S(1e-3)) {
  if (pairs < 1) throw std::invalid_argument("estimate_lipschitz: pairs = " + std::to_string(pairs) + ", expected >= 1");
  for (int i = 0; i < N; ++i)
    if (!(lo(i) < hi(i))) throw std::invalid_argument("estimate_lipschitz: box is empty in coordinate " + std::to_string(i));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  S best = S(0);
  for (int k = 0; k < pairs; ++k) {
    Vec<S, N> a, b;
    for (int i = 0; i < N; ++i) a(i) = lo(i) + (hi(i) - lo(i)) * S(U(rng));
    if (k % 2 == 0) {
      for (int i = 0; i < N; ++i) b(i) = lo(i) + (hi(i) - lo(i)) * S(U(rng));
    } else {
      for (int i = 0; i < N; ++i) b(i) = a(i) + local_scale * (hi(i) - lo(i)) * S(G(rng));
      b = b.cwiseMax(lo).cwiseMin(hi);
    }
    const S d = (a - b).norm();
    if (d > S(0)) {
      const S slope = std::abs(f(a) - f(b)) / d;
      if (slope > best) best = slope;
    }
  }
  return best;
}

}  // namespace ccmkit::rmppi
