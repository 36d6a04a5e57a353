#pragma once
// Lemma 3 in the contraction metric (docs/lemma3.md derives it): the constants and distances of the
// metric form of the bound. With W(x) the dual metric, M = W^-1 and d_M the geodesic distance,
//   |q(x) - q(y)| <= L_q^W d_M(x, y),  L_q^W = sup_x sqrt(grad q(x)^T W(x) grad q(x))
// (Cauchy-Schwarz along a geodesic), and a CCM loop contracts d_M at rate lambda: gamma =
// exp(-lambda dt) with tracking constant c = 1. D_F is measured in d_M.
//
// This header needs the ccm module (link ccmkit::ccm).

#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/ccm/geodesic.hpp"
#include "ccmkit/ccm/metric.hpp"
#include "ccmkit/rmppi/lemma3.hpp"

namespace ccmkit::rmppi {

/// Lemma 3's gamma and tracking constant in the metric form: d_M(x_t, x*_t) <= gamma^t d_M(x_0, x*_0)
/// with gamma = exp(-lambda_ccm dt) and c = 1 (no conversion between norms). Continuous time without
/// input limits, as for ccm_contraction_inputs.
inline CcmContractionInputs ccm_metric_contraction_inputs(double lambda_ccm, double dt) {
  if (!(lambda_ccm > 0) || !(dt > 0))
    throw std::invalid_argument("ccm_metric_contraction_inputs: lambda_ccm = " + std::to_string(lambda_ccm) + ", dt = " +
                                std::to_string(dt) + ", expected both > 0");
  return {std::exp(-lambda_ccm * dt), 1.0};
}

/// Exact L^W of q(x) = 1/2 (x - r)^T Q (x - r) (QuadraticTrackingCost) on the box [lo, hi] for a
/// CONSTANT dual metric W: sup sqrt((x - r)^T Q W Q (x - r)) is the maximum of a convex function, so
/// it is attained at a vertex of the box; all 2^N vertices are evaluated (N <= 16).
template <class S, int N>
S quadratic_cost_metric_lipschitz(const Mat<S, N, N>& Q, const Vec<S, N>& r, const Mat<S, N, N>& W, const Vec<S, N>& lo,
                                  const Vec<S, N>& hi) {
  static_assert(N <= 16, "quadratic_cost_metric_lipschitz enumerates 2^N vertices");
  for (int i = 0; i < N; ++i)
    if (!(lo(i) <= hi(i)) || !std::isfinite(double(lo(i))) || !std::isfinite(double(hi(i))))
      throw std::invalid_argument("quadratic_cost_metric_lipschitz: box coordinate " + std::to_string(i) + " is [" +
                                  std::to_string(double(lo(i))) + ", " + std::to_string(double(hi(i))) +
                                  "], expected finite lo <= hi");
  const Mat<S, N, N> G = Q.transpose() * W * Q;
  S best = S(0);
  for (unsigned v = 0; v < (1u << N); ++v) {
    Vec<S, N> x;
    for (int i = 0; i < N; ++i) x(i) = (v >> i) & 1u ? hi(i) : lo(i);
    const Vec<S, N> e = x - r;
    best = std::max(best, S(std::sqrt(std::max(0.0, double(e.dot(G * e))))));
  }
  return best;
}

/// A block of state coordinates [first, first + size) and a bound on the Euclidean norm of the
/// cost's gradient restricted to it.
struct GradientBlockBound {
  int first = 0, size = 0;
  double gradient_bound = 0;
};

/// L^W <= sum_b sqrt(lambda_max(W_bb)) G_b for a CONSTANT dual metric W and block bounds
/// |grad_b q| <= G_b: g^T W g = sum_{a,b} g_a^T W_ab g_b and |g_a^T W_ab g_b| <= sqrt(g_a^T W_aa g_a)
/// sqrt(g_b^T W_bb g_b) (W >= 0), so sqrt(g^T W g) <= sum_b sqrt(g_b^T W_bb g_b). The blocks must not
/// overlap (checked); coordinates outside every block must have zero gradient.
template <class S, int N>
double metric_lipschitz_from_blocks(const Mat<S, N, N>& W, const std::vector<GradientBlockBound>& blocks) {
  std::vector<int> used(N, 0);
  double total = 0;
  for (const auto& b : blocks) {
    if (b.size < 1 || b.first < 0 || b.first + b.size > N || !(b.gradient_bound >= 0))
      throw std::invalid_argument("metric_lipschitz_from_blocks: block first = " + std::to_string(b.first) + ", size = " +
                                  std::to_string(b.size) + ", gradient_bound = " + std::to_string(b.gradient_bound) +
                                  ", expected a block inside the state and a bound >= 0");
    for (int i = b.first; i < b.first + b.size; ++i)
      if (used[static_cast<std::size_t>(i)]++)
        throw std::invalid_argument("metric_lipschitz_from_blocks: coordinate " + std::to_string(i) + " is in two blocks");
    // lambda_max of the symmetric block = ||W_bb^(1/2)||_2^2 = largest singular value of W_bb.
    double lmax = 0;
    Mat<double, N, N> Wb = Mat<double, N, N>::Zero();
    for (int i = 0; i < b.size; ++i)
      for (int j = 0; j < b.size; ++j) Wb(i, j) = double(W(b.first + i, b.first + j));
    lmax = largest_singular_value<double, N>(Wb);
    total += std::sqrt(lmax) * b.gradient_bound;
  }
  return total;
}

/// L^W of a cost on a region of a state-dependent metric, sampled.
struct SampledMetricLipschitz {
  double sampled_max = 0;   ///< max of sqrt(g(x)^T W(x) g(x)) over the sampled states (a LOWER estimate)
  double margin = 0;        ///< relative margin added
  double value = 0;         ///< sampled_max (1 + margin): what the bound uses (checked on samples, not proved)
  double certified = 0;     ///< sqrt(w_upper) * euclidean_bound: a proved upper bound, given W <= w_upper I
  int samples = 0;
};

/// sup_x sqrt(g(x)^T W(x) g(x)) over the box [lo, hi] (inside the metric's region), g the
/// cost's gradient (a callable State -> State), estimated from the 2^N vertices (N <= 12), the box
/// centre and `samples` uniform states (std::mt19937_64 seeded with `seed`), times (1 + margin).
/// `euclidean_bound` >= sup |g| on the box gives the proved upper bound sqrt(w_upper) *
/// euclidean_bound alongside. Throws std::invalid_argument when the box leaves the region, is
/// empty, or W is not positive definite at a sampled state.
template <class S, int NX, int MaxTerms, class Gradient>
SampledMetricLipschitz sampled_metric_lipschitz(const Gradient& gradient, const ccm::PolynomialDualMetric<S, NX, MaxTerms>& metric,
                                                const Vec<S, NX>& lo, const Vec<S, NX>& hi, double euclidean_bound,
                                                int samples = 20000, std::uint64_t seed = 0, double margin = 0.1) {
  for (int i = 0; i < NX; ++i)
    if (!(lo(i) < hi(i)) || lo(i) < metric.region_lower(i) || hi(i) > metric.region_upper(i))
      throw std::invalid_argument("sampled_metric_lipschitz: box coordinate " + std::to_string(i) + " is [" +
                                  std::to_string(double(lo(i))) + ", " + std::to_string(double(hi(i))) +
                                  "], expected a non-empty interval inside the metric's region [" +
                                  std::to_string(double(metric.region_lower(i))) + ", " +
                                  std::to_string(double(metric.region_upper(i))) + "]");
  if (samples < 0 || !(margin >= 0) || !(euclidean_bound >= 0))
    throw std::invalid_argument("sampled_metric_lipschitz: samples = " + std::to_string(samples) + ", margin = " +
                                std::to_string(margin) + ", euclidean_bound = " + std::to_string(euclidean_bound) +
                                ", expected all >= 0");
  SampledMetricLipschitz r;
  r.margin = margin;
  const auto at = [&](const Vec<S, NX>& x) {
    const Mat<S, NX, NX> W = metric.W(x);
    Mat<S, NX, NX> L;
    if (!linalg::cholesky<S, NX>(W, L))
      throw std::invalid_argument("sampled_metric_lipschitz: W(x) is not positive definite at a state of the box");
    const Vec<S, NX> g = gradient(x);
    r.sampled_max = std::max(r.sampled_max, std::sqrt(std::max(0.0, double(g.dot(W * g)))));
    ++r.samples;
  };
  if (NX <= 12)
    for (unsigned v = 0; v < (1u << NX); ++v) {
      Vec<S, NX> x;
      for (int i = 0; i < NX; ++i) x(i) = (v >> i) & 1u ? hi(i) : lo(i);
      at(x);
    }
  at(Vec<S, NX>((lo + hi) / S(2)));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  for (int k = 0; k < samples; ++k) {
    Vec<S, NX> x;
    for (int i = 0; i < NX; ++i) x(i) = lo(i) + (hi(i) - lo(i)) * S(U(rng));
    at(x);
  }
  r.value = r.sampled_max * (1 + margin);
  r.certified = std::sqrt(double(metric.w_upper)) * euclidean_bound;
  return r;
}

/// An upper estimate of the geodesic distance d_M(a, b): min(sqrt(E), sqrt(m_upper) ||b - a||)
/// with E the energy of the solver's curve from a to b (any curve's energy bounds d_M^2 from above;
/// the solver's is a quadrature of it, exact for a constant metric) and the straight line's bound
/// sqrt(E_line) <= ||b - a|| / sqrt(w_lower) (W >= w_lower I on a convex region holding a and b).
/// Falls back to the latter when the solve fails (W not positive definite on the curve, NaN).
template <class S, int NX, int MaxTerms, class Solver>
S geodesic_distance_upper(const ccm::PolynomialDualMetric<S, NX, MaxTerms>& metric, const Solver& solver, const Vec<S, NX>& a,
                          const Vec<S, NX>& b) {
  const S line = (b - a).norm() / std::sqrt(metric.w_lower > S(0) ? metric.w_lower : S(1e-300));
  if (!(metric.w_lower > S(0)))
    throw std::invalid_argument("geodesic_distance_upper: metric w_lower = " + std::to_string(double(metric.w_lower)) +
                                ", expected > 0 (a certified metric)");
  if ((b - a).norm() == S(0)) return S(0);
  typename Solver::Result g;
  solver.solve(metric, a, b, nullptr, g);
  if (!g.metric_positive_definite || !(g.energy >= S(0)) || !std::isfinite(double(g.energy))) return line;
  const S d = std::sqrt(g.energy);
  return d < line ? d : line;
}

}  // namespace ccmkit::rmppi
