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

/// Lemma 3's gamma and tracking constant for a CCM feedback with contraction rate lambda_ccm [1/s]
/// and dual-metric bounds w_lower I <= W(x) <= w_upper I (M = W^-1, so cond(M) = w_upper / w_lower).
/// The CCM guarantees d_geo(t) <= d_geo(0) exp(-lambda_ccm t) (E = d_geo^2 decays at 2 lambda_ccm);
/// with sqrt(m_lower) ||e|| <= d_geo <= sqrt(m_upper) ||e||, m = 1 / w, the Euclidean error obeys
/// ||e_t|| <= sqrt(w_upper / w_lower) exp(-lambda_ccm dt t) ||e_0||: gamma = exp(-lambda_ccm dt),
/// c = sqrt(cond(M)). (Continuous time without input limits; the sampled, saturated loop only
/// approximates it.)
struct CcmContractionInputs {
  double gamma = 1;
  double tracking_constant = 1;
};
inline CcmContractionInputs ccm_contraction_inputs(double w_lower, double w_upper, double lambda_ccm, double dt) {
  if (!(w_lower > 0) || !(w_upper >= w_lower))
    throw std::invalid_argument("ccm_contraction_inputs: metric bounds w_lower = " + std::to_string(w_lower) +
                                ", w_upper = " + std::to_string(w_upper) + ", expected 0 < w_lower <= w_upper");
  if (!(lambda_ccm > 0) || !(dt > 0))
    throw std::invalid_argument("ccm_contraction_inputs: lambda_ccm = " + std::to_string(lambda_ccm) + ", dt = " +
                                std::to_string(dt) + ", expected both > 0");
  return {std::exp(-lambda_ccm * dt), std::sqrt(w_upper / w_lower)};
}

}  // namespace ccmkit::rmppi
