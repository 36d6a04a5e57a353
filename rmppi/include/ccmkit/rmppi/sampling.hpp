#pragma once
// The sampling core shared by the CPU and the GPU back ends: one function per rollout,
// CCMKIT_HD, allocation-free, templated on the scalar through the model.
//
// ---- The control-cost (likelihood-ratio) term, derived --------------------------------------
// Rollouts sample V = U + E, E = (eps_0 .. eps_{T-1}), eps_t ~ N(0, Sigma): the density q(V) of the
// paper's eq. 6 with mean U. The free energy and the optimal distribution are defined with respect
// to the uncontrolled density p(V) (mean 0). With v_t = u_t + eps_t,
//   log p(V) - log q(V) = sum_t [ -1/2 v^T S^-1 v + 1/2 (v - u)^T S^-1 (v - u) ]
//                       = sum_t [ -u^T S^-1 v + 1/2 u^T S^-1 u ]
//                       = -sum_t 1/2 u_t^T Sigma^-1 (u_t + 2 eps_t).
// So E_p[exp(-S/lambda)] = E_q[exp(-(S + lambda sum_t 1/2 u^T Sigma^-1 (u + 2 eps))/lambda)]: the
// term is ADDED to the cost with a PLUS sign and weight lambda. (The paper's displayed weight
// "+ sum (v + u/2)^T Sigma^-1 u" has the sign of this term inverted; Algorithm 2's nominal term
// lambda/2 (u^T S^-1 u + 2 u^T S^-1 eps) agrees with the derivation.) Lemma 2: with feedback k
// inside the real rollouts the mean is u + k and the same algebra gives
// 1/2 (u + k)^T Sigma^-1 (u + k + 2 eps). beta in [0, 1) scales the term by (1 - beta) where the
// paper does (MPPI-Generic's "gamma = lambda (1 - alpha)"); beta = 0 is the exact IS weight.
//
// ---- Clamping --------------------------------------------------------------------------------
// The control that enters the dynamics is clamped to the actuator box; the noise eps in the cost
// and in the update is the sampled one (not the clamped difference), exactly as in the paper. The
// updated sequence U and the applied control are clamped by the controllers.

#include <cmath>

#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/feedback.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/philox.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit::rmppi {

/// Everything a rollout needs besides model, cost, feedback and the sequence (trivially copyable).
template <class S, int NU>
struct SamplerConstants {
  Mat<S, NU, NU> sigma_chol = Mat<S, NU, NU>::Identity();  ///< L, Sigma = L L^T
  Mat<S, NU, NU> sigma_inv = Mat<S, NU, NU>::Identity();   ///< Sigma^-1
  S lambda = S(1);             ///< temperature
  S control_cost = S(1);       ///< lambda (1 - beta): MPPI, S_real, S_hat, candidates
  S nominal_control_cost = S(1);  ///< lambda: RMPPI nominal cost (Algorithm 2)
  S alpha = S(1000);           ///< threshold of the mixed cost
  Vec<S, NU> lower, upper;     ///< effective actuator box (settings intersected with the model)
  NoiseKey key{};
};

/// eps = L z for (sample, t) of key's stream.
template <class S, int NU>
CCMKIT_HD inline Vec<S, NU> sample_noise(const SamplerConstants<S, NU>& c, int sample, int t) {
  return c.sigma_chol * standard_normal<Vec<S, NU>>(c.key, sample, t);
}

/// 1/2 m^T Sigma^-1 (m + 2 eps): minus the log of dP/dQ for one step of a rollout whose control
/// mean is m (m = u for open-loop rollouts, m = u + k with feedback, Lemma 2).
template <class S, int NU>
CCMKIT_HD inline S likelihood_ratio_term(const Vec<S, NU>& m, const Vec<S, NU>& eps, const Mat<S, NU, NU>& sigma_inv) {
  return S(0.5) * m.dot(sigma_inv * (m + S(2) * eps));
}

/// Lemma 1's mixed cost: S~ = 1/2 S + 1/2 max(min(S_hat, alpha), S).
template <class S>
CCMKIT_HD inline S mixed_cost(S s_nominal, S s_hat, S alpha) {
  const S m = where(s_hat < alpha, s_hat, alpha);
  return S(0.5) * s_nominal + S(0.5) * where(m > s_nominal, m, s_nominal);
}

/// Tube-MPPI's reset rule (the one implementation of the CPU step and the GPU kernels): the nominal
/// state is reset to the real one, and U takes the real system's update, when the real free energy
/// is within alpha of the nominal's, F_MC(x) - F_MC(x*) < alpha.
template <class S>
CCMKIT_HD inline bool tube_nominal_reset(S free_energy_real, S free_energy_nominal, S alpha) {
  return free_energy_real - free_energy_nominal < alpha;
}

template <class S, int NU>
CCMKIT_HD inline Vec<S, NU> clamp_box(const Vec<S, NU>& u, const SamplerConstants<S, NU>& c) {
  if constexpr (lane_width<S> > 1) {  // per lane, as std::max then std::min (NaN stays NaN)
    Vec<S, NU> r;
    for (int i = 0; i < NU; ++i) {
      const S lo = where(u(i) < c.lower(i), c.lower(i), u(i));
      r(i) = where(c.upper(i) < lo, c.upper(i), lo);
    }
    return r;
  } else {
    return u.cwiseMax(c.lower).cwiseMin(c.upper);
  }
}

/// The shift at the end of a step (Algorithm 3: U_{t} <- U_{t+1}, the last entry <- fill): entry t
/// of the shifted sequence. The CPU shifts in place (ascending t), the GPU kernels write it from
/// another buffer or in place; both call this.
template <class Control>
CCMKIT_HD inline Control shifted_control(const Control* U, int t, int T, const Control& fill) {
  return t + 1 < T ? U[t + 1] : fill;
}

/// The nominal trajectory under U without noise or feedback: xs[0] = x0 and
/// xs[t + 1] = step(xs[t], clamp(U[t])) for t < T (T + 1 states; the iLQG gains are computed along
/// it). One implementation for the CPU controllers and the GPU end-of-step kernels.
template <RolloutModel M>
CCMKIT_HD inline void nominal_trajectory(const M& model, const SamplerConstants<typename M::Scalar, M::kNU>& c,
                                         const typename M::State& x0, const typename M::Control* U, int T,
                                         typename M::State* xs) {
  xs[0] = x0;
  for (int t = 0; t < T; ++t) xs[t + 1] = model.step(xs[t], clamp_box(U[t], c));
}

/// Algorithm 3's candidate i of R (R odd, h = (R - 1)/2) on the polyline from the previous nominal
/// x*_{t-1} through its propagation x_prop = step(x*_{t-1}, u_0) to the real state x:
/// p_i = x*_{t-1} + (i/h)(x_prop - x*_{t-1}) for i <= h, p_i = x_prop + ((i-h)/h)(x - x_prop) beyond,
/// and p_{R-1} = x exactly.
template <class S, int NX>
CCMKIT_HD inline Vec<S, NX> nominal_candidate(const Vec<S, NX>& x_nom_prev, const Vec<S, NX>& x_prop,
                                              const Vec<S, NX>& x, int i, int R) {
  const int h = (R - 1) / 2;
  if (i >= R - 1) return x;
  if (i <= h) return x_nom_prev + (S(i) / S(h)) * (x_prop - x_nom_prev);
  return x_prop + (S(i - h) / S(h)) * (x - x_prop);
}

/// Algorithm 3's choice: the candidate closest to x among those with F_i <= alpha (the first on
/// ties). The paper leaves open what happens when no candidate passes; we take the candidate of
/// least free energy (the first on ties), the nominal state nearest to satisfying the constraint.
/// Keeping x*_{t-1} and U instead (candidate 0) would freeze the nominal system in time for as long
/// as every candidate stays above alpha, while the real system moves on.
template <class S, int NX>
CCMKIT_HD inline int choose_nominal_candidate(const S* free_energies, int R, S alpha, const Vec<S, NX>& x_nom_prev,
                                              const Vec<S, NX>& x_prop, const Vec<S, NX>& x) {
  int chosen = -1, least = -1;
  S best = S(0);
  for (int i = 0; i < R; ++i) {
    const S F = free_energies[i];
    if (F == F && (least < 0 || F < free_energies[least])) least = i;  // NaN never least
    if (!(F <= alpha)) continue;
    const S dist = (nominal_candidate(x_nom_prev, x_prop, x, i, R) - x).norm();
    if (chosen < 0 || dist < best) {
      best = dist;
      chosen = i;
    }
  }
  if (chosen >= 0) return chosen;
  return least < 0 ? R - 1 : least;  // every F_i NaN: reset to the real state
}

/// Costs of one open-loop rollout (MPPI, Tube-MPPI, RMPPI candidates, Algorithm 3).
template <class S>
struct OpenLoopCosts {
  S state = S(0);  ///< sum_{t=1}^{T} q(x_t) + phi(x_T)
  S total = S(0);  ///< state + lambda (1 - beta) sum_t 1/2 u^T Sigma^-1 (u + 2 eps)
};

/// The noise of an open-loop rollout: drawn for `sample` (and written to out[t] unless out is null)...
template <class S, int NU>
struct SampledNoise {
  const SamplerConstants<S, NU>* c;
  int sample;
  Vec<S, NU>* out;
  CCMKIT_HD Vec<S, NU> operator()(int t) const {
    const Vec<S, NU> eps = sample_noise(*c, sample, t);
    if (out != nullptr) out[t] = eps;
    return eps;
  }
};
/// ... or given (eps[t]), e.g. the noise another rollout of the same sample has drawn.
template <class S, int NU>
struct GivenNoise {
  const Vec<S, NU>* eps;
  CCMKIT_HD Vec<S, NU> operator()(int t) const { return eps[t]; }
};

/// One open-loop rollout from x0 around U[0..T-1] with the noise eps_t = noise(t).
template <RolloutModel M, class C, class Noise>
  requires RolloutCost<C, M>
CCMKIT_HD inline OpenLoopCosts<typename M::Scalar> open_loop_rollout_noise(
    const M& model, const C& cost, const SamplerConstants<typename M::Scalar, M::kNU>& c,
    const typename M::State& x0, const typename M::Control* U, int T, const Noise& noise) {
  using S = typename M::Scalar;
  using Control = typename M::Control;
  typename M::State x = x0;
  S state = S(0), lr = S(0);
  for (int t = 0; t < T; ++t) {
    const Control eps = noise(t);
    x = model.step(x, clamp_box(Control(U[t] + eps), c));
    state += cost.running(x, t + 1);
    lr += likelihood_ratio_term(U[t], eps, c.sigma_inv);
  }
  state += cost.terminal(x);
  return {state, state + c.control_cost * lr};
}

/// One open-loop rollout from x0 around U[0..T-1] with the noise of `sample`; writes eps_t to
/// eps_out[t] unless eps_out is null. (With lanes, sample is the first sample of the block.)
template <RolloutModel M, class C>
  requires RolloutCost<C, M>
CCMKIT_HD inline OpenLoopCosts<typename M::Scalar> open_loop_rollout(
    const M& model, const C& cost, const SamplerConstants<typename M::Scalar, M::kNU>& c,
    const typename M::State& x0, const typename M::Control* U, int T, int sample,
    typename M::Control* eps_out) {
  return open_loop_rollout_noise(model, cost, c, x0, U, T,
                                 SampledNoise<typename M::Scalar, M::kNU>{&c, sample, eps_out});
}

/// One open-loop rollout with given noise eps[0..T-1] (Tube-MPPI's second start state).
template <RolloutModel M, class C>
  requires RolloutCost<C, M>
CCMKIT_HD inline OpenLoopCosts<typename M::Scalar> open_loop_rollout_with_noise(
    const M& model, const C& cost, const SamplerConstants<typename M::Scalar, M::kNU>& c,
    const typename M::State& x0, const typename M::Control* U, int T, const typename M::Control* eps) {
  return open_loop_rollout_noise(model, cost, c, x0, U, T, GivenNoise<typename M::Scalar, M::kNU>{eps});
}

/// Costs of one rollout of the augmented (nominal, real) system (Algorithm 2).
template <class S>
struct AugmentedCosts {
  S nominal_state = S(0);  ///< S_n = sum q(x*_t) + phi(x*_T)
  S hat = S(0);            ///< S^_n = sum [q(x_t) + lambda (1-beta)/2 k^T Sigma^-1 k] + phi(x_T)
  S real_state = S(0);     ///< sum q(x_t) + phi(x_T)
  S real = S(0);           ///< S^real_n = real_state + lambda (1-beta) sum 1/2 (u+k)^T S^-1 (u+k+2 eps)
  S nominal = S(0);        ///< S^nom_n = mixed_cost(S_n, S^_n, alpha) + lambda sum 1/2 u^T S^-1 (u+2 eps)
  S nominal_open_loop = S(0);  ///< S_n + lambda (1-beta) sum 1/2 u^T S^-1 (u+2 eps): F_MC(x*) as in Algorithm 3
  /// real - real_state - (nominal_open_loop - nominal_state) = lambda (1-beta) sum_t [k^T S^-1 (u + eps)
  /// + 1/2 k^T S^-1 k]: how much more likelihood-ratio cost the real rollout carries than the nominal
  /// one of the same noise (Lemma 2 gives the real rollout the mean u + k). Lemma 3's Lipschitz terms
  /// do not bound it; docs/lemma3.md carries it as its own measured term (likelihood_ratio_gap).
  S likelihood_ratio_gap = S(0);
  S contraction = S(-1);   ///< max_t (||x_t - x*_t|| / ||x_0 - x*_0||)^(1/t); -1 if x_0 = x*_0
};

/// Feedback laws that carry state along one rollout declare `RolloutState` and a 5-argument call
/// fb(t, x, x_nom, u_nom, state&). The CCM feedback does (its geodesic): each rollout warm-starts
/// the geodesic of step t from its own step t-1, on the CPU and on the GPU alike. Feedback without
/// it (gain schedules, NoFeedback) is called with 4 arguments.
template <class FB>
struct RolloutFeedbackState {
  struct None {};
  using type = None;
};
template <class FB>
  requires requires { typename FB::RolloutState; }
struct RolloutFeedbackState<FB> {
  using type = typename FB::RolloutState;
};

template <class FB, class State, class Control, class St>
CCMKIT_HD inline Control evaluate_feedback(const FB& fb, int t, const State& x, const State& x_nom, const Control& u,
                                           St& state) {
  if constexpr (requires { typename FB::RolloutState; }) {
    return fb(t, x, x_nom, u, state);
  } else {
    (void)state;
    return fb(t, x, x_nom, u);
  }
}

/// One rollout of Algorithm 2 with the noise eps_t = noise(t) (SampledNoise or GivenNoise): the
/// nominal system is driven by u*_t = clamp(U_t + eps_t), the real system by clamp(u*_t + k_t) with
/// the feedback k_t = fb(t, x_t, x*_t, u*_t).
///
/// The feedback gets the control the NOMINAL system applies at this step, u*_t (the noise
/// included), not the sequence's U_t: a tracking law is derived for x* moving under its own input.
/// The CCM min-norm law's energy-rate condition contains 2 (g_1^T M(x) - g_0^T M(x*)) (f + B u*) at the
/// two ends of the geodesic; with U_t in place of u*_t the condition misses the term
/// 2 (g_1^T M(x) B - g_0^T M(x*) B) eps_t, which vanishes only for a constant metric, so the
/// certificate would not hold inside the rollouts. Gain schedules (iLQG) ignore u*. The real
/// system's input is u*_t + k_t (then clamped to the actuator box), so that the law's "u = u* + k"
/// holds exactly wherever the box is not reached.
template <RolloutModel M, class C, class FB, class Noise>
  requires RolloutCost<C, M> && RolloutFeedback<FB, M>
CCMKIT_HD inline AugmentedCosts<typename M::Scalar> augmented_rollout_noise(
    const M& model, const C& cost, const FB& fb, const SamplerConstants<typename M::Scalar, M::kNU>& c,
    const typename M::State& x0, const typename M::State& x0_nom, const typename M::Control* U, int T,
    const Noise& noise) {
  using S = typename M::Scalar;
  using Control = typename M::Control;
  using std::pow;
  typename M::State x = x0, xn = x0_nom;
  const S e0_sq = (x0 - x0_nom).squaredNorm();
  const LaneMask<S> track_contraction = e0_sq > S(1e-24) * (S(1) + x0.squaredNorm());
  const bool track_any = lane_any<S>(track_contraction);
  AugmentedCosts<S> r;
  S lr_real = S(0), lr_nom = S(0), fb_cost = S(0);
  // Contraction estimate g = max_t (||e_t|| / ||e_0||)^(1/t) without a pow per step: keep
  // g2pow = g^(2t); a new maximum is only possible where ||e_t||^2 / ||e_0||^2 > g2pow.
  S g = S(0), g2pow = S(0);
  typename RolloutFeedbackState<FB>::type fb_state{};
  for (int t = 0; t < T; ++t) {
    const Control eps = noise(t);
    const Control u_nominal = clamp_box(Control(U[t] + eps), c);  // what the nominal system applies
    const Control k = evaluate_feedback(fb, t, x, xn, u_nominal, fb_state);
    x = model.step(x, clamp_box(Control(u_nominal + k), c));
    xn = model.step(xn, u_nominal);
    const S qx = cost.running(x, t + 1);
    r.real_state += qx;
    r.nominal_state += cost.running(xn, t + 1);
    fb_cost += S(0.5) * k.dot(c.sigma_inv * k);
    lr_real += likelihood_ratio_term(Control(U[t] + k), eps, c.sigma_inv);
    lr_nom += likelihood_ratio_term(U[t], eps, c.sigma_inv);
    if (track_any) {  // (lanes that do not track are masked out at the end)
      g2pow *= g * g;
      const S ratio_sq = (x - xn).squaredNorm() / e0_sq;
      const LaneMask<S> up = ratio_sq > g2pow;
      if (lane_any<S>(up)) {
        g = where(up, S(pow(ratio_sq, S(1) / S(2 * (t + 1)))), g);
        g2pow = where(up, ratio_sq, g2pow);
      }
    }
  }
  r.real_state += cost.terminal(x);
  r.nominal_state += cost.terminal(xn);
  r.hat = r.real_state + c.control_cost * fb_cost;
  r.real = r.real_state + c.control_cost * lr_real;
  r.nominal = mixed_cost(r.nominal_state, r.hat, c.alpha) + c.nominal_control_cost * lr_nom;
  r.nominal_open_loop = r.nominal_state + c.control_cost * lr_nom;
  r.likelihood_ratio_gap = c.control_cost * (lr_real - lr_nom);
  r.contraction = where(track_contraction, g, S(-1));
  return r;
}

/// One rollout of Algorithm 2 for sample n (eps_t written to eps_out[t] unless eps_out is null).
template <RolloutModel M, class C, class FB>
  requires RolloutCost<C, M> && RolloutFeedback<FB, M>
CCMKIT_HD inline AugmentedCosts<typename M::Scalar> augmented_rollout(
    const M& model, const C& cost, const FB& fb, const SamplerConstants<typename M::Scalar, M::kNU>& c,
    const typename M::State& x0, const typename M::State& x0_nom, const typename M::Control* U, int T,
    int sample, typename M::Control* eps_out) {
  return augmented_rollout_noise(model, cost, fb, c, x0, x0_nom, U, T,
                                 SampledNoise<typename M::Scalar, M::kNU>{&c, sample, eps_out});
}

/// Monte-Carlo free energy F_MC = -lambda log((1/N) sum_n exp(-S_n / lambda)) of total costs
/// S_n (likelihood-ratio term included), computed stably, with the normalised weights' statistics.
/// Note: the paper's Algorithm 3 writes -lambda log(sum) without 1/N; that shifts F by
/// -lambda log N, which would make the threshold alpha depend on the sample count, so the mean
/// is used here (it is the estimator of eq. 5 and of Lemma 3).
template <class S>
struct FreeEnergy {
  S value = S(0);
  S std_error = S(0);          ///< lambda sqrt(1/ESS - 1/N)
  S min_cost = S(0);           ///< baseline rho = min_n S_n
  S normalizer = S(0);         ///< eta = sum_n exp(-(S_n - rho)/lambda)
  S effective_samples = S(0);  ///< ESS = (sum w)^2 / sum w^2
};

/// A rollout whose cost is not finite (a diverged model) is treated as this cost: weight 0 unless
/// every rollout diverged (then the weights are uniform).
template <class S>
CCMKIT_HD constexpr S cost_ceiling() {
  return sizeof(S) >= 8 ? S(1e300) : S(1e30);
}
template <class S>
CCMKIT_HD inline S sanitized_cost(S c) {
  constexpr S kHuge = cost_ceiling<S>();
  return (c == c && c < kHuge && c > -kHuge) ? c : kHuge;
}

/// The unnormalised importance weight exp(-(S_n - rho)/lambda) of a total cost S_n against the
/// baseline rho = min_n S_n (a non-finite cost weighs as cost_ceiling): the one formula of the CPU
/// free energies and weights and of the GPU's free_energy_kernel.
template <class S>
CCMKIT_HD inline S unnormalised_weight(S cost, S rho, S lambda) {
  using std::exp;
  return exp(-(sanitized_cost(cost) - rho) / lambda);
}

/// The free-energy statistics from the baseline rho = min_n S_n and the sums eta = sum_n w_n,
/// eta2 = sum_n w_n^2 of w_n = exp(-(S_n - rho)/lambda): shared by the CPU loop below and the GPU's
/// block reductions.
template <class S>
CCMKIT_HD inline FreeEnergy<S> free_energy_from_sums(S rho, S eta, S eta2, int n, S lambda) {
  using std::log;
  using std::sqrt;
  FreeEnergy<S> f;
  f.min_cost = rho;
  f.normalizer = eta;
  f.value = rho - lambda * log(eta / S(n));
  f.effective_samples = eta * eta / eta2;
  const S v = S(1) / f.effective_samples - S(1) / S(n);
  f.std_error = lambda * sqrt(v > S(0) ? v : S(0));
  return f;
}

template <class S>
inline FreeEnergy<S> free_energy(const S* costs, int n, S lambda);

/// Lemma 3's likelihood-ratio term (docs/lemma3.md, Step 4): sum_n w*_n gap_n with w*_n the
/// normalised weights of the nominal open-loop costs (the weights of F_MC(x*)) and gap_n the
/// rollouts' likelihood_ratio_gap. With d_n = S^real_n - S^nom_n for the rollouts of one noise
/// sample, Jensen's inequality gives F_MC(x) - F_MC(x*) = -lambda log sum_n w*_n exp(-d_n / lambda)
/// <= sum_n w*_n d_n, so F_MC(x) <= F_MC(x*) + max_n (state-cost difference) + this term, exactly
/// for the Monte-Carlo estimates. One implementation for the CPU controllers (the step report)
/// and the GPU controller (on demand from its downloaded costs).
template <class S>
inline S weighted_likelihood_ratio_gap(const S* nominal_open_loop_costs, const S* gaps, int n, S lambda) {
  const FreeEnergy<S> f = free_energy(nominal_open_loop_costs, n, lambda);
  S sum = S(0);
  for (int i = 0; i < n; ++i) {
    const S w = unnormalised_weight(nominal_open_loop_costs[i], f.min_cost, lambda) / f.normalizer;
    if (w > S(0)) sum += w * gaps[i];
  }
  return sum;
}

template <class S>
inline FreeEnergy<S> free_energy(const S* costs, int n, S lambda) {
  using std::exp;
  auto finite_cost = [&](int i) { return sanitized_cost(costs[i]); };
  S rho = finite_cost(0);
  for (int i = 1; i < n; ++i)
    if (finite_cost(i) < rho) rho = finite_cost(i);
  S eta = S(0), eta2 = S(0);
  for (int i = 0; i < n; ++i) {
    const S w = unnormalised_weight(costs[i], rho, lambda);
    eta += w;
    eta2 += w * w;
  }
  return free_energy_from_sums(rho, eta, eta2, n, lambda);
}

}  // namespace ccmkit::rmppi
