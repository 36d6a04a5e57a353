#pragma once
// MPPI, Tube-MPPI and Robust MPPI (Gandhi et al., RA-L 2021, Algorithms 1-3) on the CPU.
//
// Solver/data split: each controller owns its settings, model, cost, the importance-sampling
// sequence U and the sample buffers; the per-rollout work is the CCMKIT_HD code of sampling.hpp,
// looped over samples by a ThreadPool (settings.threads). Noise is counter-based (philox.hpp):
// iteration k of a controller uses key (seed, k, stream), so runs are reproducible and the GPU
// back end can regenerate identical noise.
//
// Conventions: lambda is a temperature (weights exp(-S/lambda)); costs are summed over the horizon;
// the control sequence U has T entries, U[0] is applied now; after a step U is shifted by one with
// settings.shift_fill appended; every control that leaves a controller is clamped to the box
// (settings bounds intersected with the model's).
//
// Exception safety (strong guarantee of step(), optimize(), set_control_sequence() and
// set_nominal_state()): a call either succeeds or throws and leaves the controller exactly as it was
// before the call: control sequence, nominal state (and whether it is set), iteration counter (the
// noise key, so the RNG stream), last_noise/last_weights/last_costs and the other last_* reports,
// the feedback provider and RMPPI's gamma estimate. How: every step computes into scratch buffers
// (Scratch below, and a scratch copy of the provider) and commits them with O(1) swaps only after
// every check has passed; nothing that can throw runs after the first swap.
//   - A non-finite measured state or control sequence: std::invalid_argument naming the value.
//   - A non-finite cost or model output inside a rollout: not an error. The rollout's total cost is
//     replaced by cost_ceiling() (sanitized_cost, sampling.hpp), i.e. weight 0; if every rollout is
//     non-finite the weights are uniform. This is the documented safe result.
//   - A non-finite result that leaves the controller (applied control, updated sequence, nominal
//     state or trajectory, Lemma 3's D_F = ||step(x, u) - x|| + ||x* - x||: e.g. the model returns
//     NaN on the nominal trajectory or at the measured state, or a feedback law returns NaN):
//     std::runtime_error naming the quantity; nothing committed.
//   - A failed feedback update (iLQG: Quu not positive definite, non-finite nominal trajectory):
//     the provider's exception propagates; nothing committed.
//   - CCM feedback with a geodesic that fails or does not converge: CcmFeedback returns its
//     documented safe correction (the law on the last iterate, or 0 when the metric is not positive
//     definite on the curve; ccm_feedback.hpp), so the step succeeds with finite controls.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/feedback.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/sampling.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/rmppi/step_report.hpp"
#include "ccmkit/rmppi/thread_pool.hpp"

namespace ccmkit::rmppi {

namespace detail {

/// std::invalid_argument naming `what` and the values unless v is finite (measured states, sequences).
// (string_view: the success path allocates nothing.)
template <class V>
void require_finite_input(const V& v, std::string_view what) {
  if (v.allFinite()) return;
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(double(v(i)));
  throw std::invalid_argument("rmppi controller: " + std::string(what) + " (" + s + ") is not finite, expected finite values");
}

/// std::runtime_error unless a computed result is finite (nothing has been committed when it throws).
template <class V>
void require_finite_result(const V& v, std::string_view what) {
  if (v.allFinite()) return;
  std::string s;
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + std::to_string(double(v(i)));
  throw std::runtime_error("rmppi controller step: " + std::string(what) + " (" + s +
                           ") is not finite (model or feedback returned NaN/inf); the controller is unchanged");
}

/// std::runtime_error naming the first non-finite state of a nominal trajectory (the message is
/// built only on failure: no allocation per step).
template <class State>
void require_finite_trajectory(const std::vector<State>& xs) {
  for (std::size_t t = 1; t < xs.size(); ++t)
    if (!xs[t].allFinite()) require_finite_result(xs[t], "nominal trajectory state " + std::to_string(t));
}

/// The threshold alpha of an algorithm's settings (NaN for MPPI, which has none).
template <class Set>
typename Set::Scalar threshold_of(const Set& s) {
  if constexpr (requires { s.alpha; }) {
    return s.alpha;
  } else {
    return std::numeric_limits<typename Set::Scalar>::quiet_NaN();
  }
}

/// Validates an algorithm's settings and derives the sampler's constants from them.
template <RolloutModel M, class Set>
SamplerConstants<typename M::Scalar, M::kNU> make_constants(const M& model, const Set& s) {
  using S = typename M::Scalar;
  validate(s);
  SamplerConstants<S, M::kNU> c;
  linalg::cholesky<S, M::kNU>(s.sigma, c.sigma_chol);
  c.sigma_inv = linalg::cholesky_inverse<S, M::kNU>(c.sigma_chol);
  c.lambda = s.lambda;
  c.control_cost = s.lambda * (S(1) - s.beta);
  c.nominal_control_cost = s.lambda;
  c.alpha = threshold_of(s);
  c.lower = s.control_lower.cwiseMax(model.control_lower());
  c.upper = s.control_upper.cwiseMin(model.control_upper());
  for (int i = 0; i < M::kNU; ++i)
    if (!(c.lower(i) <= c.upper(i)))
      throw std::invalid_argument("rmppi settings: control_lower/control_upper do not intersect the model's control box in channel " +
                                  std::to_string(i));
  c.key.seed = s.seed;
  return c;
}

/// Normalised weights w_n = exp(-(S_n - rho)/lambda) / eta into w (same convention as free_energy).
template <class S>
void normalised_weights(const std::vector<S>& costs, const FreeEnergy<S>& f, S lambda, std::vector<S>& w) {
  w.resize(costs.size());
  for (std::size_t i = 0; i < costs.size(); ++i) {
    w[i] = unnormalised_weight(costs[i], f.min_cost, lambda) / f.normalizer;
  }
}

}  // namespace detail

/// Completes a step report whose u_applied and x_nominal are set: F_MC and standard errors of the
/// real and nominal systems, the effective sample count of the weights that updated U, and the
/// measured inputs of Lemma 3: the threshold, the horizon, F_MC(x*) = f_bound (the nominal estimate;
/// the real one after a Tube-MPPI reset), the contraction estimate and the two distances of D_F
/// (Lemma3Diagnostics, lemma3.hpp, evaluates the bound from them). One implementation for the CPU
/// and GPU controllers; MPPI passes its single estimate as both systems.
template <RolloutModel M, class Set>
void complete_report(const M& model, const Set& settings, const typename M::State& x,
                     const FreeEnergy<typename M::Scalar>& f_real, const FreeEnergy<typename M::Scalar>& f_nom,
                     typename M::Scalar effective_samples, typename M::Scalar f_bound, typename M::Scalar contraction,
                     StepReport<typename M::Scalar, M::kNX, M::kNU>& r) {
  r.free_energy_real = f_real.value;
  r.free_energy_nominal = f_nom.value;
  r.std_error_real = f_real.std_error;
  r.std_error_nominal = f_nom.std_error;
  r.effective_samples = effective_samples;
  r.alpha = detail::threshold_of(settings);
  r.horizon = settings.horizon;
  r.free_energy_bound = f_bound;
  r.contraction_estimate = contraction;
  r.step_distance = (model.step(x, r.u_applied) - x).norm();
  r.tracking_distance = (r.x_nominal - x).norm();
}

/// The scalar executor: one rollout per sample, the reference implementation (and the only one for
/// double controllers). The batched executor, SimdRollouts, is in batched.hpp.
struct ScalarRollouts {
  static constexpr bool kBatched = false;
  static constexpr const char* name() { return "scalar"; }
  template <class S, int NU>
  struct NoiseSum {};  // the scalar executor stores the noise instead
};

/// Shared CPU machinery: settings (Set: the algorithm's settings struct), constants, pool, sequence
/// and buffers. Exec: how the rollouts are executed (ScalarRollouts or SimdRollouts, batched.hpp).
template <RolloutModel M, class C, class Set, class Exec = ScalarRollouts>
  requires RolloutCost<C, M>
class SamplerCore {
 public:
  using Scalar = typename M::Scalar;
  using S = Scalar;
  using State = typename M::State;
  using Control = typename M::Control;
  using SettingsType = Set;
  using Executor = Exec;
  using Report = StepReport<S, M::kNX, M::kNU>;

  SamplerCore(const M& model, const C& cost, const SettingsType& settings)
      : model_(model), cost_(cost), settings_(settings), consts_(detail::make_constants(model, settings)),
        pool_(std::make_unique<ThreadPool>(settings.threads)) {
    const std::size_t T = static_cast<std::size_t>(settings_.horizon);
    U_.assign(T, clamp_box(Control(Control::Zero()), consts_));
    // Zero until the first pass (Eigen vectors are not value-initialised by resize).
    eps_.assign(T * static_cast<std::size_t>(settings_.samples), Control(Control::Zero()));
    costs_.resize(static_cast<std::size_t>(settings_.samples));
  }

  const SettingsType& settings() const { return settings_; }
  /// Changes the settings between steps. Validated first: std::invalid_argument naming the bad
  /// value, and the controller is unchanged (strong guarantee). What carries over: the control
  /// sequence U (cut to, or extended with shift_fill to, the new horizon, and clamped to the new
  /// box), the iteration counter, the nominal state and the feedback provider. The noise key takes
  /// the new seed from the next step on. When samples or horizon change, the last_* buffers of the
  /// previous step are reset to their state at construction (they described the old sizes).
  void set_settings(const SettingsType& settings) {
    SamplerConstants<S, M::kNU> consts = detail::make_constants(model_, settings);  // validates
    std::unique_ptr<ThreadPool> pool =
        settings.threads != settings_.threads ? std::make_unique<ThreadPool>(settings.threads) : nullptr;
    const std::size_t T = static_cast<std::size_t>(settings.horizon);
    std::vector<Control> U(T);
    const Control fill_new = clamp_box(settings.shift_fill, consts);
    for (std::size_t t = 0; t < T; ++t) U[t] = t < U_.size() ? clamp_box(U_[t], consts) : fill_new;
    const bool resized = settings.samples != settings_.samples || settings.horizon != settings_.horizon;
    std::vector<Control> eps;
    std::vector<S> costs;
    if (resized) {  // as at construction
      eps.assign(T * static_cast<std::size_t>(settings.samples), Control(Control::Zero()));
      costs.resize(static_cast<std::size_t>(settings.samples));
    }
    // Commit (no-throw from here on).
    settings_ = settings;
    consts_ = consts;
    if (pool) std::swap(pool_, pool);
    std::swap(U_, U);
    if (resized) {
      std::swap(eps_, eps);
      std::swap(costs_, costs);
      weights_.clear();
    }
  }
  const M& model() const { return model_; }
  M& model() { return model_; }
  const C& cost() const { return cost_; }
  C& cost() { return cost_; }  ///< e.g. to advance a tracking reference between steps
  const SamplerConstants<S, M::kNU>& constants() const { return consts_; }
  const std::vector<Control>& control_sequence() const { return U_; }
  /// Replaces U (clamped to the box). std::invalid_argument for a wrong length or a non-finite
  /// control; U is then unchanged.
  void set_control_sequence(const std::vector<Control>& U) {
    if (U.size() != U_.size())
      throw std::invalid_argument("set_control_sequence: got " + std::to_string(U.size()) + " controls, expected horizon = " +
                                  std::to_string(U_.size()));
    for (std::size_t t = 0; t < U.size(); ++t)
      if (!U[t].allFinite()) detail::require_finite_input(U[t], "set_control_sequence: control " + std::to_string(t));
    for (std::size_t t = 0; t < U.size(); ++t) U_[t] = clamp_box(U[t], consts_);
  }
  /// The noise of the last sampling pass, sample-major: eps[n * T + t]. Empty with the batched
  /// executor, which keeps no noise buffer (batched.hpp).
  const std::vector<Control>& last_noise() const { return eps_; }
  /// The normalised weights that produced the last update of the sequence U.
  const std::vector<S>& last_weights() const { return weights_; }
  /// Total costs of the last pass from the sampled (MPPI: real, Tube-MPPI: nominal) state.
  const std::vector<S>& last_costs() const { return costs_; }
  std::uint64_t iteration() const { return iteration_; }

 protected:
  int T() const { return settings_.horizon; }
  int N() const { return settings_.samples; }

  SamplerConstants<S, M::kNU> constants_for(std::uint32_t stream) const {
    SamplerConstants<S, M::kNU> c = consts_;
    c.key.iteration = static_cast<std::uint32_t>(iteration_);
    c.key.stream = stream;
    return c;
  }

  /// Where a step computes before it commits (strong guarantee, see the header comment): the
  /// buffers are swapped with the live ones on commit, so no copy and, after warm-up, no allocation.
  struct Scratch {
    std::vector<Control> U, eps;
    std::vector<S> costs, costs_real, weights;
  };

  /// Open-loop pass from x around U (stream 0): out[n] = total cost; eps (N*T) filled if non-null.
  void open_loop_pass(const State& x, const std::vector<Control>& U, std::vector<S>& out, std::vector<Control>* eps) {
    const auto c = constants_for(0);
    const int T_ = T();
    out.resize(static_cast<std::size_t>(N()));
    if (eps != nullptr) eps->resize(static_cast<std::size_t>(N()) * static_cast<std::size_t>(T_));
    pool_->parallel_for(N(), [&](int b, int e) {
      for (int n = b; n < e; ++n)
        out[static_cast<std::size_t>(n)] =
            open_loop_rollout(model_, cost_, c, x, U.data(), T_, n, eps ? &(*eps)[static_cast<std::size_t>(n * T_)] : nullptr)
                .total;
    });
  }

  /// U_out[t] = clamp(U[t] + sum_n w_n eps[n, t]) (U_out must not alias U).
  void weighted_update(const std::vector<Control>& U, const std::vector<S>& w, const std::vector<Control>& eps,
                       std::vector<Control>& U_out) {
    const int T_ = T(), N_ = N();
    U_out.resize(U.size());
    pool_->parallel_for(T_, [&](int b, int e) {
      for (int t = b; t < e; ++t) {
        Control d = Control::Zero();
        for (int n = 0; n < N_; ++n) d += w[static_cast<std::size_t>(n)] * eps[static_cast<std::size_t>(n * T_ + t)];
        U_out[static_cast<std::size_t>(t)] = clamp_box(Control(U[static_cast<std::size_t>(t)] + d), consts_);
      }
    });
  }

  /// The batched executor's update: U_out[t] = clamp(U[t] + sum_n w_n eps[n, t]) from the weighted
  /// noise sum of its pass and the free energy of the same costs.
  template <class Sum>
  void fused_update(const std::vector<Control>& U, const Sum& sum, const FreeEnergy<S>& f, std::vector<Control>& U_out) const {
    U_out.resize(U.size());
    for (std::size_t t = 0; t < U.size(); ++t)
      U_out[t] = clamp_box(Control(U[t] + sum.weighted_noise(static_cast<int>(t), f, settings_.lambda)), consts_);
  }

  Control weighted_first_noise(const std::vector<S>& w, const std::vector<Control>& eps) const {
    Control d = Control::Zero();
    for (int n = 0; n < N(); ++n) d += w[static_cast<std::size_t>(n)] * eps[static_cast<std::size_t>(n * T())];
    return d;
  }

  static void require_finite_sequence(const std::vector<Control>& U, const char* what) {
    for (std::size_t t = 0; t < U.size(); ++t)
      if (!U[t].allFinite()) detail::require_finite_result(U[t], std::string(what) + " " + std::to_string(t));
  }

  static void shift(std::vector<Control>& U, const Control& fill) {
    const int T_ = static_cast<int>(U.size());
    for (int t = 0; t < T_; ++t) U[static_cast<std::size_t>(t)] = shifted_control(U.data(), t, T_, fill);
  }
  Control fill() const { return clamp_box(settings_.shift_fill, consts_); }


  M model_;
  C cost_;
  SettingsType settings_;
  SamplerConstants<S, M::kNU> consts_;
  std::unique_ptr<ThreadPool> pool_;  // owned, so controllers are movable
  std::vector<Control> U_;
  std::vector<Control> eps_;
  std::vector<S> costs_, weights_;
  std::uint64_t iteration_ = 0;
  Scratch scratch_;
};

/// Information-theoretic MPPI (Williams et al.) with importance sampling around U.
template <RolloutModel M, class C, class Exec = ScalarRollouts>
  requires RolloutCost<C, M>
class Mppi : public SamplerCore<M, C, MppiSettings<typename M::Scalar, M::kNU>, Exec> {
  using Base = SamplerCore<M, C, MppiSettings<typename M::Scalar, M::kNU>, Exec>;

 public:
  using typename Base::Control;
  using typename Base::Report;
  using typename Base::S;
  using typename Base::State;
  using Base::Base;

  /// One importance-sampling iteration at x (no shift, nothing applied): U <- U + sum_n w_n E^n.
  /// Strong guarantee (header comment).
  FreeEnergy<S> optimize(const State& x) {
    const FreeEnergy<S> f = compute(x);
    commit();
    return f;
  }

  /// optimize, apply U[0], shift. Strong guarantee (header comment).
  Report step(const State& x) {
    const FreeEnergy<S> f = compute(x);
    auto& s = this->scratch_;
    Report r;
    r.u_applied = clamp_box(s.U[0], this->consts_);
    r.x_nominal = x;
    complete_report(this->model_, this->settings_, x, f, f, f.effective_samples, f.value,
                    S(1), r);
    detail::require_finite_result(r.u_applied, "applied control");
    detail::require_finite_result(Vec<S, 1>::Constant(r.step_distance), "Lemma 3's D_F (model step at the measured state)");
    Base::shift(s.U, this->fill());
    commit();
    return r;
  }

 private:
  /// The iteration into scratch_ (U, eps, costs, weights); throws before anything is committed.
  FreeEnergy<S> compute(const State& x) {
    detail::require_finite_input(x, "measured state");
    auto& s = this->scratch_;
    if constexpr (Exec::kBatched) {
      typename Exec::template NoiseSum<S, M::kNU> sum;
      Exec::open_loop_pass(this->model_, this->cost_, this->constants_for(0), &x, 1, this->U_, this->N(), *this->pool_,
                           &s.costs, &sum);
      s.eps.clear();
      const FreeEnergy<S> f = free_energy(s.costs.data(), this->N(), this->settings_.lambda);
      detail::normalised_weights(s.costs, f, this->settings_.lambda, s.weights);
      this->fused_update(this->U_, sum, f, s.U);
      Base::require_finite_sequence(s.U, "updated control");
      return f;
    } else {
      this->open_loop_pass(x, this->U_, s.costs, &s.eps);
      const FreeEnergy<S> f = free_energy(s.costs.data(), this->N(), this->settings_.lambda);
      detail::normalised_weights(s.costs, f, this->settings_.lambda, s.weights);
      this->weighted_update(this->U_, s.weights, s.eps, s.U);
      Base::require_finite_sequence(s.U, "updated control");
      return f;
    }
  }
  void commit() noexcept {
    auto& s = this->scratch_;
    std::swap(this->U_, s.U);
    std::swap(this->eps_, s.eps);
    std::swap(this->costs_, s.costs);
    std::swap(this->weights_, s.weights);
    ++this->iteration_;
  }
};

/// Tube-MPPI: the sampler runs around a nominal state immune to disturbances; both the nominal and
/// the real state are rolled out with the same noise around the nominal sequence U. If
/// F_MC(x) - F_MC(x*) < alpha the nominal is reset to the real state and U to the real system's
/// updated sequence; otherwise U takes the nominal update. The ancillary feedback is applied
/// outside the sampler: u = U[0] + fb(0, x, x*, U[0]). Then x* <- step(x*, U[0]) and U shifts.
template <RolloutModel M, class C, class P, class Exec = ScalarRollouts>
  requires RolloutCost<C, M> && FeedbackProvider<P, M>
class TubeMppi : public SamplerCore<M, C, TubeMppiSettings<typename M::Scalar, M::kNU>, Exec> {
  using Base = SamplerCore<M, C, TubeMppiSettings<typename M::Scalar, M::kNU>, Exec>;

 public:
  using typename Base::Control;
  using typename Base::Report;
  using typename Base::S;
  using typename Base::SettingsType;
  using typename Base::State;

  TubeMppi(const M& model, const C& cost, const SettingsType& settings, P provider = P{})
      : Base(model, cost, settings), provider_(std::move(provider)), provider_scratch_(provider_) {}

  P& provider() { return provider_; }
  const State& nominal_state() const { return x_nom_; }
  /// Sets x*; std::invalid_argument (nothing changed) unless x is finite.
  void set_nominal_state(const State& x) {
    detail::require_finite_input(x, "set_nominal_state: state");
    x_nom_ = x;
    initialised_ = true;
  }
  /// Total costs of the last pass from the real state (same noise as last_costs()).
  const std::vector<S>& last_real_costs() const { return costs_real_; }
  /// SamplerCore::set_settings; the nominal state and the provider are kept.
  void set_settings(const SettingsType& settings) {
    const bool resized = settings.samples != this->N() || settings.horizon != this->T();
    Base::set_settings(settings);
    if (resized) costs_real_.clear();
  }

  /// One Tube-MPPI iteration. Strong guarantee (header comment): computes into scratch (buffers,
  /// nominal state and trajectory, a copy of the provider) and commits after every check.
  Report step(const State& x) {
    detail::require_finite_input(x, "measured state");
    auto& s = this->scratch_;
    const State x_start = initialised_ ? x_nom_ : x;
    const S lambda = this->settings_.lambda;
    [[maybe_unused]] std::array<typename Exec::template NoiseSum<S, M::kNU>, 2> sums;  // batched: nominal, real
    if constexpr (Exec::kBatched) {
      const State starts[2] = {x_start, x};  // one pass, both start states, the same noise
      std::vector<S> costs[2];
      std::swap(costs[0], s.costs);
      std::swap(costs[1], s.costs_real);
      Exec::open_loop_pass(this->model_, this->cost_, this->constants_for(0), starts, 2, this->U_, this->N(), *this->pool_,
                           costs, sums.data());
      std::swap(costs[0], s.costs);
      std::swap(costs[1], s.costs_real);
      s.eps.clear();
    } else {
      this->open_loop_pass(x_start, this->U_, s.costs, &s.eps);
      this->open_loop_pass(x, this->U_, s.costs_real, nullptr);  // same key: same noise
    }
    const FreeEnergy<S> f_nom = free_energy(s.costs.data(), this->N(), lambda);
    const FreeEnergy<S> f_real = free_energy(s.costs_real.data(), this->N(), lambda);
    Report r;
    r.nominal_reset = tube_nominal_reset(f_real.value, f_nom.value, this->settings_.alpha);
    const State xn = r.nominal_reset ? x : x_start;
    if (r.nominal_reset) {
      detail::normalised_weights(s.costs_real, f_real, lambda, s.weights);
    } else {
      detail::normalised_weights(s.costs, f_nom, lambda, s.weights);
    }
    if constexpr (Exec::kBatched) {
      this->fused_update(this->U_, sums[r.nominal_reset ? 1 : 0], r.nominal_reset ? f_real : f_nom, s.U);
    } else {
      this->weighted_update(this->U_, s.weights, s.eps, s.U);
    }
    Base::require_finite_sequence(s.U, "updated control");
    xs_scratch_.resize(s.U.size() + 1);
    nominal_trajectory(this->model_, this->consts_, xn, s.U.data(), this->T(), xs_scratch_.data());
    detail::require_finite_trajectory(xs_scratch_);
    provider_scratch_ = provider_;  // copy-assignment reuses the scratch copy's storage
    provider_scratch_.update(xs_scratch_.data(), s.U.data(), this->T());
    const auto fb = provider_scratch_.feedback();
    const Control u0 = s.U[0];
    r.u_applied = clamp_box(Control(u0 + fb(0, x, xn, u0)), this->consts_);
    r.x_nominal = xn;
    const FreeEnergy<S>& f_used = r.nominal_reset ? f_real : f_nom;
    complete_report(this->model_, this->settings_, x, f_real, f_nom, f_used.effective_samples, f_used.value,
                    S(1), r);
    const State x_next = this->model_.step(xn, clamp_box(u0, this->consts_));
    detail::require_finite_result(r.u_applied, "applied control");
    detail::require_finite_result(Vec<S, 1>::Constant(r.step_distance), "Lemma 3's D_F (model step at the measured state)");
    detail::require_finite_result(x_next, "next nominal state");
    Base::shift(s.U, this->fill());
    // Commit (no-throw from here on).
    std::swap(this->U_, s.U);
    std::swap(this->eps_, s.eps);
    std::swap(this->costs_, s.costs);
    std::swap(costs_real_, s.costs_real);
    std::swap(this->weights_, s.weights);
    std::swap(xs_nom_, xs_scratch_);
    std::swap(provider_, provider_scratch_);
    x_nom_ = x_next;
    initialised_ = true;
    ++this->iteration_;
    return r;
  }

 private:
  P provider_;
  P provider_scratch_;  // a copy of provider_ that each step updates; swapped in on commit
  State x_nom_ = State::Zero();
  bool initialised_ = false;
  std::vector<S> costs_real_;
  std::vector<State> xs_nom_, xs_scratch_;
};

/// Result of Algorithm 3 (nominal state propagation).
template <class S, int NX, int NU>
struct NominalPropagation {
  std::vector<Vec<S, NX>> candidates;    ///< p_0 = x*_{t-1}, p_h = x*_t (h = (R-1)/2), p_{R-1} = x_t
  std::vector<S> free_energies;          ///< F_i from candidate_samples rollouts each
  /// The candidates' rollout costs, candidate i's in [i Nc, (i + 1) Nc): Lemma 3's Monte-Carlo error
  /// of the chosen candidate's estimate is measured from them (docs/lemma3.md, E_M^V).
  std::vector<S> candidate_costs;
  int chosen = 0;                        ///< a (least F_i when no candidate has F_i <= alpha)
  Vec<S, NX> x_nominal = Vec<S, NX>::Zero();  ///< p_a
  std::vector<Vec<S, NU>> sequence;      ///< U^a (shifted for a > 0)
};

/// Robust MPPI (Algorithm 1 with the AIS of Algorithm 2 and the NSP of Algorithm 3).
/// step(x): (1) unless first call, x*, U <- NominalStatePropagation(x, x*, U); (2) the provider
/// gets the nominal trajectory (iLQG gains along it); (3) AIS; (4) u = U_0 + k(0, x, x*, U_0)
/// + sum_n w^real_n eps^n_0 with w^real from S^real; (5) U <- U + sum_n w^nom_n E^n with w^nom
/// from S^nom. The state the caller passes next time is the measurement after applying u.
template <RolloutModel M, class C, class P, class Exec = ScalarRollouts>
  requires RolloutCost<C, M> && FeedbackProvider<P, M>
class Rmppi : public SamplerCore<M, C, RmppiSettings<typename M::Scalar, M::kNU>, Exec> {
  using Base = SamplerCore<M, C, RmppiSettings<typename M::Scalar, M::kNU>, Exec>;

 public:
  using typename Base::Control;
  using typename Base::Report;
  using typename Base::S;
  using typename Base::SettingsType;
  using typename Base::State;
  using Propagation = NominalPropagation<S, M::kNX, M::kNU>;

  Rmppi(const M& model, const C& cost, const SettingsType& settings, P provider = P{})
      : Base(model, cost, settings), provider_(std::move(provider)), provider_scratch_(provider_) {}

  P& provider() { return provider_; }
  const State& nominal_state() const { return x_nom_; }
  /// Sets x* (and skips the next nominal state propagation, as on the first call);
  /// std::invalid_argument (nothing changed) unless x is finite.
  void set_nominal_state(const State& x) {
    detail::require_finite_input(x, "set_nominal_state: state");
    x_nom_ = x;
    initialised_ = true;
    skip_propagation_ = true;
  }
  const std::vector<AugmentedCosts<S>>& last_augmented_costs() const { return aug_; }
  const Propagation& last_propagation() const { return prop_; }
  S gamma_estimate() const { return gamma_estimate_; }
  /// SamplerCore::set_settings; the nominal state, the provider and the gamma estimate are kept.
  void set_settings(const SettingsType& settings) {
    const bool resized = settings.samples != this->N() || settings.horizon != this->T() ||
                         settings.candidates != this->settings_.candidates ||
                         settings.candidate_samples != this->settings_.candidate_samples;
    Base::set_settings(settings);
    if (resized) {
      aug_.clear();
      prop_ = Propagation{};
    }
  }

  /// Algorithm 3 for the real state x from the current x* (= x*_{t-1}) and U (no side effects).
  Propagation nominal_state_propagation(const State& x) const {
    detail::require_finite_input(x, "measured state");
    const int R = this->settings_.candidates, Nc = this->settings_.candidate_samples;
    const int T_ = this->T();
    Propagation p;
    const State x_prop = this->model_.step(x_nom_, clamp_box(this->U_[0], this->consts_));
    p.candidates.resize(static_cast<std::size_t>(R));
    for (int i = 0; i < R; ++i) p.candidates[static_cast<std::size_t>(i)] = nominal_candidate(x_nom_, x_prop, x, i, R);
    std::vector<Control> shifted = this->U_;
    Base::shift(shifted, this->fill());
    // Common random numbers: sample j of every candidate uses the same noise (stream 1), so the
    // F_i differ by the start state and sequence only.
    const auto c = this->constants_for(1);
    std::vector<S> costs(static_cast<std::size_t>(R * Nc));
    if constexpr (Exec::kBatched) {
      std::vector<const std::vector<Control>*> sequences(static_cast<std::size_t>(R), &shifted);
      sequences[0] = &this->U_;
      Exec::candidate_pass(this->model_, this->cost_, c, p.candidates, sequences, Nc, *this->pool_, costs);
    } else {
      this->pool_->parallel_for(R * Nc, [&](int b, int e) {
        for (int k = b; k < e; ++k) {
          const int i = k / Nc, j = k % Nc;
          const std::vector<Control>& Ui = i == 0 ? this->U_ : shifted;
          costs[static_cast<std::size_t>(k)] =
              open_loop_rollout(this->model_, this->cost_, c, p.candidates[static_cast<std::size_t>(i)], Ui.data(), T_, j, nullptr)
                  .total;
        }
      });
    }
    p.free_energies.resize(static_cast<std::size_t>(R));
    for (int i = 0; i < R; ++i)
      p.free_energies[static_cast<std::size_t>(i)] = free_energy(costs.data() + i * Nc, Nc, this->settings_.lambda).value;
    // No candidate passes: the one of least free energy (choose_nominal_candidate).
    p.chosen = choose_nominal_candidate(p.free_energies.data(), R, this->settings_.alpha, x_nom_, x_prop, x);
    p.x_nominal = p.candidates[static_cast<std::size_t>(p.chosen)];
    p.sequence = p.chosen == 0 ? this->U_ : shifted;
    p.candidate_costs = std::move(costs);
    return p;
  }

  /// One RMPPI iteration. Strong guarantee (header comment): computes into scratch (buffers,
  /// propagation, nominal trajectory, a copy of the provider) and commits after every check.
  Report step(const State& x) {
    detail::require_finite_input(x, "measured state");
    auto& s = this->scratch_;
    Report r;
    State xn = x;
    const bool propagate = initialised_ && !skip_propagation_;
    if (!initialised_) {
      u_start_ = this->U_;
    } else if (!propagate) {
      xn = x_nom_;
      u_start_ = this->U_;
    } else {
      prop_scratch_ = nominal_state_propagation(x);
      xn = prop_scratch_.x_nominal;
      u_start_ = prop_scratch_.sequence;
      r.candidate = prop_scratch_.chosen;
      r.nominal_reset = prop_scratch_.chosen == this->settings_.candidates - 1;
    }

    // Feedback along the nominal trajectory (into the scratch copy of the provider).
    xs_scratch_.resize(u_start_.size() + 1);
    nominal_trajectory(this->model_, this->consts_, xn, u_start_.data(), this->T(), xs_scratch_.data());
    detail::require_finite_trajectory(xs_scratch_);
    provider_scratch_ = provider_;  // copy-assignment reuses the scratch copy's storage
    provider_scratch_.update(xs_scratch_.data(), u_start_.data(), this->T());
    const auto fb = provider_scratch_.feedback();

    // Algorithm 2.
    const auto c = this->constants_for(0);
    const int T_ = this->T();
    const std::size_t N_ = static_cast<std::size_t>(this->N());
    const State x0 = x, xn0 = xn;
    [[maybe_unused]] typename Exec::template NoiseSum<S, M::kNU> sum_nom, sum_real_first;
    if constexpr (Exec::kBatched) {
      Exec::augmented_pass(this->model_, this->cost_, fb, c, x0, xn0, u_start_, this->N(), *this->pool_, aug_scratch_, sum_nom,
                           sum_real_first);
      s.eps.clear();
    } else {
      aug_scratch_.resize(N_);
      s.eps.resize(N_ * static_cast<std::size_t>(T_));
      this->pool_->parallel_for(this->N(), [&](int b, int e) {
        for (int n = b; n < e; ++n)
          aug_scratch_[static_cast<std::size_t>(n)] = augmented_rollout(this->model_, this->cost_, fb, c, x0, xn0, u_start_.data(),
                                                                        T_, n, &s.eps[static_cast<std::size_t>(n * T_)]);
      });
    }
    const S lambda = this->settings_.lambda;
    real_.resize(N_);
    nom_.resize(N_);
    nom_open_.resize(N_);
    S contraction = S(-1);
    for (std::size_t n = 0; n < N_; ++n) {
      real_[n] = aug_scratch_[n].real;
      nom_[n] = aug_scratch_[n].nominal;
      nom_open_[n] = aug_scratch_[n].nominal_open_loop;
      contraction = std::max(contraction, aug_scratch_[n].contraction);
    }
    const S gamma_next = (contraction >= S(0) && std::isfinite(contraction)) ? contraction : gamma_estimate_;
    const FreeEnergy<S> f_real = free_energy(real_.data(), this->N(), lambda);
    const FreeEnergy<S> f_nom_mixed = free_energy(nom_.data(), this->N(), lambda);
    const FreeEnergy<S> f_nom = free_energy(nom_open_.data(), this->N(), lambda);

    // Applied control from the real-system weights, with the pre-update U_0 (Algorithm 1).
    detail::normalised_weights(real_, f_real, lambda, s.weights);
    const Control u0 = u_start_[0];
    Control first_noise;
    if constexpr (Exec::kBatched) {
      first_noise = sum_real_first.weighted_noise(0, f_real, lambda);
    } else {
      first_noise = this->weighted_first_noise(s.weights, s.eps);
    }
    r.u_applied = clamp_box(Control(u0 + fb(0, x, xn, u0) + first_noise), this->consts_);
    // Sequence update from the nominal (mixed) weights.
    detail::normalised_weights(nom_, f_nom_mixed, lambda, s.weights);
    if constexpr (Exec::kBatched) {
      this->fused_update(u_start_, sum_nom, f_nom_mixed, s.U);
    } else {
      this->weighted_update(u_start_, s.weights, s.eps, s.U);
    }

    r.x_nominal = xn;
    complete_report(this->model_, this->settings_, x, f_real, f_nom, f_nom_mixed.effective_samples, f_nom.value,
                    gamma_next, r);
    gap_.resize(N_);
    for (std::size_t n = 0; n < N_; ++n) gap_[n] = aug_scratch_[n].likelihood_ratio_gap;
    r.likelihood_ratio_gap = weighted_likelihood_ratio_gap(nom_open_.data(), gap_.data(), this->N(), lambda);
    detail::require_finite_result(r.u_applied, "applied control");
    detail::require_finite_result(Vec<S, 1>::Constant(r.step_distance), "Lemma 3's D_F (model step at the measured state)");
    Base::require_finite_sequence(s.U, "updated control");

    // Commit (no-throw from here on).
    std::swap(this->U_, s.U);
    std::swap(this->eps_, s.eps);
    std::swap(this->weights_, s.weights);
    std::swap(aug_, aug_scratch_);
    std::swap(xs_nom_, xs_scratch_);
    std::swap(provider_, provider_scratch_);
    if (propagate) std::swap(prop_, prop_scratch_);
    x_nom_ = xn;
    initialised_ = true;
    skip_propagation_ = false;
    gamma_estimate_ = gamma_next;
    ++this->iteration_;
    return r;
  }

 private:
  P provider_;
  State x_nom_ = State::Zero();
  bool initialised_ = false, skip_propagation_ = false;
  std::vector<AugmentedCosts<S>> aug_, aug_scratch_;
  std::vector<S> real_, nom_, nom_open_, gap_;  // per-step temporaries (no accessor)
  std::vector<State> xs_nom_, xs_scratch_;
  std::vector<Control> u_start_;  // the sequence this step samples around (scratch)
  Propagation prop_, prop_scratch_;
  P provider_scratch_;  // a copy of provider_ that each step updates; swapped in on commit
  S gamma_estimate_ = S(1);
};

}  // namespace ccmkit::rmppi
