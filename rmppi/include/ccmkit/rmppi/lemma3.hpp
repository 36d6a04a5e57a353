#pragma once
// Lemma 3 (the free-energy growth bound): its right-hand side for one step report (lemma3_terms and
// the diagnostics object Lemma3Diagnostics, one implementation for the CPU and GPU controllers;
// inputs in settings.hpp: Lemma3Settings, result in step_report.hpp: Lemma3Terms), helpers for its
// inputs, and the pieces of its
// right-hand side in any distance (docs/lemma3.md derives each):
//  - lemma3_growth_factor / lemma3_bound: the bound from its constants and the two distances of
//    D_F, the same formula for the Euclidean form (distances ||.||) and the metric form (geodesic
//    distances d_M, lemma3_metric.hpp);
//  - closed_loop_sampled_rate: a sampled (lower) estimate of the worst-case per-step rate of a
//    gain-scheduled (iLQG) loop;
//  - free_energy_jackknife_std_error / free_energy_bootstrap_std_error: resampling estimates of the
//    Monte-Carlo error of F_MC that do not collapse at a small effective sample size as the
//    delta-method standard error (FreeEnergy::std_error <= lambda) does.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/sampling.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/rmppi/step_report.hpp"
#include "ccmkit/systems/config.hpp"

namespace ccmkit::rmppi {

/// The growth factor c (L_phi gamma^T + L_q sum_{t=1}^{T} gamma^t) of Lemma 3 (any gamma > 0;
/// gamma > 1 is allowed: a rate without contraction makes the sum grow geometrically).
///
/// The sum runs over t = 1..T because ccmkit's path cost charges q after every step, S = sum_{t=1}^{T}
/// q(x_t) + phi(x_T) (costs.hpp), and e_t obeys ||e_t|| <= c gamma^t ||e_0||. The paper writes
/// (1 - gamma^T) / (1 - gamma) = sum_{t=0}^{T-1} gamma^t (a cost charged before each step). For
/// gamma < 1 the paper's sum is the larger (by 1 - gamma^T), for gamma > 1 it is smaller by the factor
/// gamma and would understate the bound: the derivation's sum is used (docs/lemma3.md).
template <class S>
CCMKIT_HD S lemma3_growth_factor(S lipschitz_terminal, S lipschitz_running, S gamma, int horizon, S tracking_constant = S(1)) {
  using std::abs;
  using std::pow;
  const S gT = pow(gamma, S(horizon));
  if (!(gT < S(1e300)) && gamma > S(1)) return S(INFINITY);  // an expanding rate too large to sum: no bound
  const S geometric = abs(gamma - S(1)) < S(1e-12) ? S(horizon) : gamma * (S(1) - gT) / (S(1) - gamma);
  return tracking_constant * (lipschitz_terminal * gT + lipschitz_running * geometric);
}

/// Lemma 3's right-hand sides (step_report.hpp, Lemma3Terms) for one step report and the inputs
/// `l` (validated by the caller): the one implementation used for the CPU and GPU controllers.
/// alpha is l.alpha when set, else the report's; gamma is l.gamma when > 0, else the report's
/// contraction_estimate; E_M^V is l.mc_error_bound when >= 0, else mc_error_sigmas times the larger
/// standard error. Throws std::invalid_argument when neither gives alpha (an MPPI report without
/// Lemma3Settings::alpha) or the report is not finite.
template <class S, int NX, int NU>
Lemma3Terms<S> lemma3_terms(const Lemma3Settings<S>& l, const StepReport<S, NX, NU>& rep) {
  const S alpha = std::isnan(double(l.alpha)) ? rep.alpha : l.alpha;
  if (std::isnan(double(alpha)))
    throw std::invalid_argument("lemma3_terms: alpha is NaN: the report's controller has no threshold (MPPI); set "
                                "Lemma3Settings::alpha to the value to compare with");
  if (rep.horizon < 1) throw std::invalid_argument("lemma3_terms: report.horizon = " + std::to_string(rep.horizon) + ", expected >= 1 (a report of a step)");
  const S gamma = l.gamma > S(0) ? l.gamma : rep.contraction_estimate;
  const int T = rep.horizon;
  Lemma3Terms<S> r;
  r.alpha_minus_free_energy_nominal = alpha - rep.free_energy_bound;
  r.alpha_minus_free_energy_real = alpha - rep.free_energy_real;
  r.mc_error_bound = l.mc_error_bound >= S(0) ? l.mc_error_bound
                                              : l.mc_error_sigmas * std::max(rep.std_error_real, rep.std_error_nominal);
  r.gamma = gamma;
  r.growth_factor = lemma3_growth_factor(l.lipschitz_terminal, l.lipschitz_running, gamma, T, l.tracking_constant);
  r.d_f = rep.step_distance + rep.tracking_distance;
  const S common = S(2) * r.mc_error_bound + r.growth_factor * (r.d_f + l.disturbance_bound);
  r.rhs = r.alpha_minus_free_energy_nominal + common;
  r.rhs_proof = r.alpha_minus_free_energy_real + common;
  return r;
}

/// Lemma 3's right-hand sides for the growth from `rep` (step 0) to `next` (step 1): the terms of
/// the one-report form with the next step's Monte-Carlo error (E_M^V bounds the estimates at step 1,
/// unless l.mc_error_bound fixes it) and its likelihood-ratio gap G_LR added (docs/lemma3.md). Throws
/// std::invalid_argument when next's gap is not finite (the GPU controller leaves it NaN in the
/// report: set it from GpuRmppi::last_likelihood_ratio_gap()).
template <class S, int NX, int NU>
Lemma3Terms<S> lemma3_terms(const Lemma3Settings<S>& l, const StepReport<S, NX, NU>& rep, const StepReport<S, NX, NU>& next) {
  if (!std::isfinite(double(next.likelihood_ratio_gap)))
    throw std::invalid_argument("lemma3_terms: the next report's likelihood_ratio_gap = " +
                                std::to_string(double(next.likelihood_ratio_gap)) +
                                ", expected a finite value (GPU reports: set it from last_likelihood_ratio_gap())");
  Lemma3Terms<S> r = lemma3_terms(l, rep);
  if (!(l.mc_error_bound >= S(0))) {
    const S e_next = l.mc_error_sigmas * std::max(next.std_error_real, next.std_error_nominal);
    r.rhs += S(2) * (e_next - r.mc_error_bound);
    r.rhs_proof += S(2) * (e_next - r.mc_error_bound);
    r.mc_error_bound = e_next;
  }
  r.likelihood_ratio_gap = next.likelihood_ratio_gap;
  r.rhs += r.likelihood_ratio_gap;
  r.rhs_proof += r.likelihood_ratio_gap;
  return r;
}

/// Lemma 3 diagnostics: the bound's inputs (Lemma3Settings, validated on construction and on
/// set_settings) and its evaluation on the reports of any MPPI-family controller, CPU or GPU. Kept
/// apart from the controllers: a step does not depend on it, and one run can be evaluated with
/// several sets of constants (the Euclidean and the metric forms, docs/lemma3.md).
template <class S>
class Lemma3Diagnostics {
 public:
  explicit Lemma3Diagnostics(const Lemma3Settings<S>& settings = {}) : settings_(checked(settings)) {}
  const Lemma3Settings<S>& settings() const { return settings_; }
  /// std::invalid_argument naming the bad input (the old settings are kept).
  void set_settings(const Lemma3Settings<S>& settings) { settings_ = checked(settings); }
  /// Lemma 3's terms for one step report (lemma3_terms).
  template <int NX, int NU>
  Lemma3Terms<S> evaluate(const StepReport<S, NX, NU>& report) const {
    return lemma3_terms(settings_, report);
  }

 private:
  static const Lemma3Settings<S>& checked(const Lemma3Settings<S>& s) {
    validate(s);
    return s;
  }
  Lemma3Settings<S> settings_;
};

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

/// One form of Lemma 3's right-hand side at one step (docs/lemma3.md).
template <class S>
struct Lemma3Bound {
  S growth_factor = S(0);  ///< c (L_phi gamma^T + L_q sum_{t=1}^{T} gamma^t)
  S d_f = S(0);            ///< D_F = dist(F(x_0, u), x_0) + dist(x*_0, x_0) in the form's distance
  S rhs = S(0);            ///< (alpha - F_MC(x*_0)) + 2 E_M^V + growth (D_F + D) + G_LR: the statement
  S rhs_proof = S(0);      ///< (alpha - F_MC(x_0)) + 2 E_M^V + growth (D_F + D) + G_LR: the proof's form
};

/// Lemma 3's right-hand sides from the free-energy estimates, the Monte-Carlo error E_M^V, the growth
/// factor and the two distances of D_F, dist_step = dist(F(x_0, u), x_0) and dist_track =
/// dist(x*_0, x_0), the disturbance bound in the same distance, and the measured likelihood-ratio
/// gap G_LR of the step that estimates F_MC(x_1) (StepReport::likelihood_ratio_gap of that step).
/// In the Euclidean form the distances are norms (lemma3_terms); in the metric form they are
/// geodesic distances and the constants are measured in the metric (lemma3_metric.hpp). Throws
/// std::invalid_argument on a negative or NaN distance, error or disturbance, or a NaN gap.
template <class S>
Lemma3Bound<S> lemma3_bound(S alpha, S free_energy_nominal, S free_energy_real, S mc_error, S growth_factor, S dist_step,
                            S dist_track, S disturbance = S(0), S likelihood_ratio_gap = S(0)) {
  const auto nonneg = [](S v, const char* what) {
    if (!(v >= S(0)))
      throw std::invalid_argument(std::string("lemma3_bound: ") + what + " = " + std::to_string(double(v)) + ", expected >= 0");
  };
  nonneg(mc_error, "mc_error");
  nonneg(dist_step, "dist_step");
  nonneg(dist_track, "dist_track");
  nonneg(disturbance, "disturbance");
  if (std::isnan(double(growth_factor))) throw std::invalid_argument("lemma3_bound: growth_factor is NaN");
  if (std::isnan(double(likelihood_ratio_gap))) throw std::invalid_argument("lemma3_bound: likelihood_ratio_gap is NaN");
  Lemma3Bound<S> b;
  b.growth_factor = growth_factor;
  b.d_f = dist_step + dist_track;
  const S common = S(2) * mc_error + growth_factor * (b.d_f + disturbance) + likelihood_ratio_gap;
  b.rhs = (alpha - free_energy_nominal) + common;
  b.rhs_proof = (alpha - free_energy_real) + common;
  return b;
}

/// Largest singular value ||A||_2 of a small square matrix: the square root of the largest
/// eigenvalue of A^T A by cyclic Jacobi rotations (device-safe, no Eigen decomposition).
template <class T, int N>
CCMKIT_HD T largest_singular_value(const Mat<T, N, N>& A) {
  using std::abs;
  using std::sqrt;
  Mat<T, N, N> B = A.transpose() * A;
  for (int sweep = 0; sweep < 50; ++sweep) {
    T off = T(0), diag = T(0);
    for (int p = 0; p < N; ++p) {
      diag += B(p, p) * B(p, p);
      for (int q = p + 1; q < N; ++q) off += B(p, q) * B(p, q);
    }
    if (!(off > T(1e-30) * diag)) break;
    for (int p = 0; p < N; ++p)
      for (int q = p + 1; q < N; ++q) {
        if (B(p, q) == T(0)) continue;
        const T theta = (B(q, q) - B(p, p)) / (T(2) * B(p, q));
        const T t = (theta >= T(0) ? T(1) : T(-1)) / (abs(theta) + sqrt(theta * theta + T(1)));
        const T c = T(1) / sqrt(t * t + T(1)), s = t * c;
        for (int k = 0; k < N; ++k) {  // B <- J^T B J with the rotation J in the (p, q) plane
          const T bkp = B(k, p), bkq = B(k, q);
          B(k, p) = c * bkp - s * bkq;
          B(k, q) = s * bkp + c * bkq;
        }
        for (int k = 0; k < N; ++k) {
          const T bpk = B(p, k), bqk = B(q, k);
          B(p, k) = c * bpk - s * bqk;
          B(q, k) = s * bpk + c * bqk;
        }
      }
  }
  T m = T(0);
  for (int p = 0; p < N; ++p) m = B(p, p) > m ? B(p, p) : m;
  return sqrt(m);
}

/// A SAMPLED estimate of the worst-case per-step rate of a gain-scheduled loop
/// u_t = u*_t + K_t (x - x*_t) (iLQG): the largest ||A_t(x) + B_t(x) K_t||_2 of the model's one-step
/// Jacobians (for forward Euler I + dt (A(x) + B(x) K_t)) over the nominal states x*_t, t < T, the
/// states x*_t +- e0 r_t / ||e0|| and `samples_per_step` states x*_t + e per step, e uniform in the
/// ball of radius r_t (seeded, deterministic). The radius follows the tube the error can occupy
/// under the rates found so far: r_0 = radius and r_{t+1} = r_t max(1, g_t) with g_t the largest rate
/// at step t, so a loop that expands is probed where its error goes; it stops growing at
/// 100 radius (beyond that the linearisation says nothing the bound could use).
///
/// It is a LOWER estimate of the true worst case (the supremum over every state the error can
/// reach), not a bound: it is reported as a sampled rate and carries no guarantee. Clamped controls
/// are not modelled. It may exceed 1 (then the geometric sum of Lemma 3 grows). xs: T+1 states
/// (the trajectory the gains were computed along), us and K: T entries.
template <class Model, class Gain>
typename Model::Scalar closed_loop_sampled_rate(const Model& model, const std::vector<typename Model::State>& xs,
                                                const std::vector<typename Model::Control>& us, const std::vector<Gain>& K,
                                                const typename Model::State& e0, typename Model::Scalar radius,
                                                int samples_per_step, std::uint64_t seed) {
  using S = typename Model::Scalar;
  using State = typename Model::State;
  constexpr int NX = Model::kNX;
  if (us.empty() || K.size() < us.size() || xs.size() < us.size())
    throw std::invalid_argument("closed_loop_sampled_rate: got " + std::to_string(xs.size()) + " states, " +
                                std::to_string(us.size()) + " controls and " + std::to_string(K.size()) +
                                " gains, expected T + 1, T >= 1 and T");
  if (!(radius >= S(0)) || samples_per_step < 0)
    throw std::invalid_argument("closed_loop_sampled_rate: radius = " + std::to_string(double(radius)) +
                                ", samples_per_step = " + std::to_string(samples_per_step) + ", expected >= 0 both");
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> G(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  S worst = S(0);
  const auto at = [&](std::size_t t, const State& e) {
    const auto J = model.jacobians(State(xs[t] + e), typename Model::Control(us[t] + K[t] * e));
    const Mat<S, NX, NX> Acl = J.A + J.B * K[t];
    const S g = largest_singular_value<S, NX>(Acl);
    if (g == g && g > worst) worst = g;
  };
  const S n0 = e0.norm();
  S r_t = radius;
  for (std::size_t t = 0; t < us.size(); ++t) {
    const S before = worst;
    worst = S(0);  // the largest rate at step t
    const State e_t = n0 > S(0) ? State(e0 * (r_t / n0)) : State(State::Zero());
    at(t, State::Zero());
    at(t, e_t);
    at(t, State(-e_t));
    for (int k = 0; k < samples_per_step; ++k) {
      State d;
      for (int i = 0; i < NX; ++i) d(i) = S(G(rng));
      const S n = d.norm();
      if (!(n > S(0))) continue;
      at(t, State(d * (r_t * S(std::pow(U(rng), 1.0 / NX)) / n)));
    }
    r_t = std::min(r_t * std::max(S(1), worst), S(100) * radius);
    worst = std::max(worst, before);
  }
  return worst;
}

namespace detail {
// exp(-(S_i - rho)/lambda) of the sanitized costs, rho = their minimum; the index of the minimum.
template <class S>
std::vector<S> free_energy_weights(const S* costs, int n, S lambda, S& rho, int& argmin) {
  if (n < 2 || !(lambda > S(0)))
    throw std::invalid_argument("free-energy error: n = " + std::to_string(n) + ", lambda = " + std::to_string(double(lambda)) +
                                ", expected n >= 2 and lambda > 0");
  argmin = 0;
  for (int i = 1; i < n; ++i)
    if (sanitized_cost(costs[i]) < sanitized_cost(costs[argmin])) argmin = i;
  rho = sanitized_cost(costs[argmin]);
  std::vector<S> w(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) w[static_cast<std::size_t>(i)] = std::exp(-(sanitized_cost(costs[i]) - rho) / lambda);
  return w;
}
}  // namespace detail

/// Jackknife standard error of F_MC = -lambda log((1/n) sum exp(-S_i / lambda)):
/// sqrt((n-1)/n sum_i (F_(i) - mean F_(.))^2) over the n leave-one-out estimates F_(i), each in
/// closed form from the weight sums (O(n), no random numbers). Leaving out the best rollout is what
/// moves F_MC most when a few rollouts carry the weight, and the jackknife sees that move; the
/// delta-method error lambda sqrt(1/ESS - 1/n) cannot exceed lambda however large it is.
/// Non-finite costs count as the cost ceiling (sampling.hpp: sanitized_cost).
template <class S>
S free_energy_jackknife_std_error(const S* costs, int n, S lambda) {
  S rho;
  int best;
  const std::vector<S> w = detail::free_energy_weights(costs, n, lambda, rho, best);
  double eta = 0;
  for (S v : w) eta += double(v);
  // Without the best rollout: re-baselined at the second-best cost (avoids 0 / 0 when every other
  // weight underflows).
  int second = best == 0 ? 1 : 0;
  for (int i = 0; i < n; ++i)
    if (i != best && sanitized_cost(costs[i]) < sanitized_cost(costs[second])) second = i;
  const double rho2 = double(sanitized_cost(costs[second]));
  double eta2 = 0;
  for (int i = 0; i < n; ++i)
    if (i != best) eta2 += std::exp(-(double(sanitized_cost(costs[i])) - rho2) / double(lambda));
  const double l = double(lambda), m = double(n - 1);
  std::vector<double> f(static_cast<std::size_t>(n));
  double mean = 0;
  for (int i = 0; i < n; ++i) {
    const double rest = eta - double(w[static_cast<std::size_t>(i)]);
    f[static_cast<std::size_t>(i)] = i == best || !(rest > 0) ? rho2 - l * std::log(eta2 / m) : double(rho) - l * std::log(rest / m);
    mean += f[static_cast<std::size_t>(i)];
  }
  mean /= double(n);
  double ss = 0;
  for (double v : f) ss += (v - mean) * (v - mean);
  return S(std::sqrt(double(n - 1) / double(n) * ss));
}

/// Bootstrap standard error of F_MC: the standard deviation of F_MC over `resamples` resamples of
/// the n costs with replacement (std::mt19937_64 seeded with `seed`: deterministic), each resample
/// baselined at its own best cost (no underflow). Non-finite costs count as the cost ceiling.
template <class S>
S free_energy_bootstrap_std_error(const S* costs, int n, S lambda, int resamples = 200, std::uint64_t seed = 0) {
  if (resamples < 2)
    throw std::invalid_argument("free_energy_bootstrap_std_error: resamples = " + std::to_string(resamples) + ", expected >= 2");
  if (n < 2 || !(lambda > S(0)))
    throw std::invalid_argument("free_energy_bootstrap_std_error: n = " + std::to_string(n) + ", lambda = " +
                                std::to_string(double(lambda)) + ", expected n >= 2 and lambda > 0");
  std::vector<double> c(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) c[static_cast<std::size_t>(i)] = double(sanitized_cost(costs[i]));
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::vector<double> r(static_cast<std::size_t>(n));
  double sum = 0, sum2 = 0;
  const double l = double(lambda);
  for (int b = 0; b < resamples; ++b) {
    double m = 1e308;
    for (auto& v : r) {
      v = c[static_cast<std::size_t>(pick(rng))];
      m = std::min(m, v);
    }
    double eta = 0;
    for (double v : r) eta += std::exp(-(v - m) / l);
    const double F = m - l * std::log(eta / double(n));
    sum += F;
    sum2 += F * F;
  }
  const double mean = sum / resamples;
  const double var = (sum2 - resamples * mean * mean) / (resamples - 1);
  return S(std::sqrt(var > 0 ? var : 0));
}

/// Lemma 3's E_M^V at a stated confidence level: the `level` quantile of |F*_b - F_MC| over
/// `resamples` bootstrap resamples F*_b of the n costs (each re-baselined at its own best cost;
/// std::mt19937_64 seeded with `seed`: deterministic), times `inflation`. A percentile of the
/// resampled deviations instead of a multiple of a standard error: at a small effective sample size
/// the deviations are far from Gaussian (a resample that omits the best rollout, which happens with
/// probability (1 - 1/n)^n ~ 37%, moves F_MC by about the gap to the second best), and a multiple
/// of the standard deviation then covers much less than its Gaussian level (docs/lemma3.md measures
/// both). Throws std::invalid_argument unless 0 < level < 1, resamples >= 2, inflation > 0.
template <class S>
S free_energy_bootstrap_error(const S* costs, int n, S lambda, double level, int resamples = 1000, std::uint64_t seed = 0,
                              double inflation = 1.0) {
  if (!(level > 0 && level < 1) || resamples < 2 || !(inflation > 0))
    throw std::invalid_argument("free_energy_bootstrap_error: level = " + std::to_string(level) + ", resamples = " +
                                std::to_string(resamples) + ", inflation = " + std::to_string(inflation) +
                                ", expected 0 < level < 1, resamples >= 2 and inflation > 0");
  if (n < 2 || !(lambda > S(0)))
    throw std::invalid_argument("free_energy_bootstrap_error: n = " + std::to_string(n) + ", lambda = " +
                                std::to_string(double(lambda)) + ", expected n >= 2 and lambda > 0");
  std::vector<double> c(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) c[static_cast<std::size_t>(i)] = double(sanitized_cost(costs[i]));
  const double l = double(lambda);
  const auto F_of = [&](const std::vector<double>& v) {
    double m = 1e308;
    for (double x : v) m = std::min(m, x);
    double eta = 0;
    for (double x : v) eta += std::exp(-(x - m) / l);
    return m - l * std::log(eta / double(v.size()));
  };
  const double F = F_of(c);
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::vector<double> r(static_cast<std::size_t>(n)), dev(static_cast<std::size_t>(resamples));
  for (int b = 0; b < resamples; ++b) {
    for (auto& v : r) v = c[static_cast<std::size_t>(pick(rng))];
    dev[static_cast<std::size_t>(b)] = std::abs(F_of(r) - F);
  }
  const std::size_t k = std::min(dev.size() - 1, static_cast<std::size_t>(std::ceil(level * double(resamples))) - 1);
  std::nth_element(dev.begin(), dev.begin() + static_cast<std::ptrdiff_t>(k), dev.end());
  return S(inflation * dev[k]);
}

}  // namespace ccmkit::rmppi
