#pragma once
// Plain settings structs of the MPPI family and their validation (the per-step report is in
// step_report.hpp). One struct per algorithm: SamplerSettings (what every sampler needs; MPPI's
// settings are exactly these), TubeMppiSettings and RmppiSettings (the sampler's plus their own),
// Settings (all of them, for configurations that choose the algorithm at run time; it converts to
// each), and Lemma3Settings, the inputs of the Lemma 3 diagnostics (lemma3.hpp), which no controller
// reads. A controller's settings can be changed between steps (set_settings, validated).
// Every struct has cast<T>() (scalar_cast, systems/scalar_cast.hpp): the same values in scalar T.

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/systems/scalar_cast.hpp"

namespace ccmkit::rmppi {

/// Inputs of Lemma 3's right-hand side (how each is obtained is written next to it). They belong to
/// the diagnostics (Lemma3Diagnostics, lemma3.hpp), not to any controller: a controller's step does
/// not depend on them.
template <class S>
struct Lemma3Settings {
  /// alpha of the bound. NaN (default): the threshold of the controller that made the report
  /// (Tube-MPPI, RMPPI). MPPI has no threshold: set a value to compare its free energies with one.
  S alpha = std::numeric_limits<S>::quiet_NaN();
  /// L_q: Lipschitz constant of the running cost q in the Euclidean norm. Analytic where possible
  /// (CircleCost::robust_lipschitz_bound), else estimate_lipschitz() (lemma3.hpp), which gives an
  /// empirical LOWER estimate from random pairs. 0 = unknown (the delta term is then 0: report only).
  S lipschitz_running = S(0);
  /// L_phi: Lipschitz constant of the terminal cost phi.
  S lipschitz_terminal = S(0);
  /// gamma: per-step contraction rate, ||x_t - x*_t|| <= c gamma^t ||x_0 - x*_0||.
  ///  > 0: use this value. For CCM feedback with rate lambda_ccm: gamma = exp(-lambda_ccm dt) holds in
  ///       the Riemannian distance; in the Euclidean norm set tracking_constant c = sqrt(cond(M)) =
  ///       sqrt(m_upper / m_lower) (d_geo <= sqrt(m_up) ||e|| and ||e|| <= d_geo / sqrt(m_low)).
  ///  <= 0: use the report's contraction_estimate: RMPPI estimates it every step from its AIS
  ///       rollouts (iLQG, any feedback): gamma_hat = max over rollouts and t of
  ///       (||x_t - x*_t|| / ||x_0 - x*_0||)^(1/t); an empirical estimate on the sampled
  ///       trajectories, not a guarantee (the paper: iLQG has none). MPPI and Tube-MPPI report 1.
  S gamma = S(0);
  /// c >= 1 in ||e_t|| <= c gamma^t ||e_0|| (1 = the paper's eq. 6).
  S tracking_constant = S(1);
  /// E_M^V: bound on the Monte-Carlo error of the free-energy estimates. >= 0: use it. < 0:
  /// estimate it as mc_error_sigmas * max(se_real, se_nominal), se = lambda sqrt(1/ESS - 1/N) the
  /// delta-method standard error of F_MC = -lambda log(mean w).
  S mc_error_bound = S(-1);
  S mc_error_sigmas = S(3);
  /// D: bound on the disturbance, ||w|| <= D (the paper's proof carries it, its statement drops it;
  /// 0 reproduces the statement).
  S disturbance_bound = S(0);

  /// The same inputs in scalar T (scalar_cast, systems/scalar_cast.hpp).
  template <class T>
  Lemma3Settings<T> cast() const {
    return {T(alpha), T(lipschitz_running), T(lipschitz_terminal), T(gamma), T(tracking_constant),
            T(mc_error_bound), T(mc_error_sigmas), T(disturbance_bound)};
  }
};

/// What every sampler of the family needs (defaults in brackets). MPPI's settings are exactly these
/// (MppiSettings); Tube-MPPI and RMPPI add their own fields.
template <class S, int NU>
struct SamplerSettings {
  using Scalar = S;
  using Control = Vec<S, NU>;
  static constexpr int kNU = NU;
  int samples = 1024;              ///< N rollouts per iteration [1024]
  int horizon = 50;                ///< T steps per rollout [50]; dt is the model's
  S lambda = S(1);                 ///< temperature lambda > 0 [1]: weights exp(-S/lambda)
  Mat<S, NU, NU> sigma = Mat<S, NU, NU>::Identity();  ///< covariance Sigma of eps_t ~ N(0, Sigma) [I]
  /// beta in [0, 1) [0]: control-cost smoothing; the likelihood-ratio term is scaled by
  /// lambda (1 - beta) in MPPI, S_real, S_hat and the candidates (Algorithms 2, 3) and by lambda in
  /// the RMPPI nominal cost (Algorithm 2). beta = 0 is the exact importance-sampling weight.
  S beta = S(0);
  Control control_lower = Control::Constant(-std::numeric_limits<S>::infinity());  ///< intersected
  Control control_upper = Control::Constant(std::numeric_limits<S>::infinity());   ///< with the model's box
  Control shift_fill = Control::Zero();  ///< u_{T-1} after a shift (Algorithm 3: 0) [0]
  std::uint64_t seed = 0;          ///< noise key (philox.hpp) [0]
  int threads = 1;                 ///< CPU worker threads [1] (the GPU controllers ignore it)

 protected:
  template <class T>
  void cast_sampler_into(SamplerSettings<T, NU>& s) const {
    s.samples = samples;
    s.horizon = horizon;
    s.lambda = T(lambda);
    s.sigma = sigma.template cast<T>();
    s.beta = T(beta);
    s.control_lower = control_lower.template cast<T>();
    s.control_upper = control_upper.template cast<T>();
    s.shift_fill = shift_fill.template cast<T>();
    s.seed = seed;
    s.threads = threads;
  }
  template <class, int>
  friend struct SamplerSettings;
};

/// MPPI (Williams et al.): the sampler's settings and nothing else.
template <class S, int NU>
struct MppiSettings : SamplerSettings<S, NU> {
  template <class T>
  MppiSettings<T, NU> cast() const {
    MppiSettings<T, NU> s;
    this->cast_sampler_into(s);
    return s;
  }
};

/// Tube-MPPI: the sampler's settings and the reset threshold.
template <class S, int NU>
struct TubeMppiSettings : SamplerSettings<S, NU> {
  /// alpha > 0 [1000]: the nominal state is reset to the real one when F_MC(x) - F_MC(x*) < alpha.
  S alpha = S(1000);
  template <class T>
  TubeMppiSettings<T, NU> cast() const {
    TubeMppiSettings<T, NU> s;
    this->cast_sampler_into(s);
    s.alpha = T(alpha);
    return s;
  }
};

/// RMPPI: the sampler's settings, the free-energy threshold and the nominal state propagation's
/// line search (Algorithm 3).
template <class S, int NU>
struct RmppiSettings : SamplerSettings<S, NU> {
  /// alpha > 0 [1000]: a candidate nominal state is admissible when its F_i <= alpha (Algorithm 3).
  S alpha = S(1000);
  int candidates = 9;              ///< R, odd >= 3 [9]
  int candidate_samples = 64;      ///< samples per candidate free energy [64]
  template <class T>
  RmppiSettings<T, NU> cast() const {
    RmppiSettings<T, NU> s;
    this->cast_sampler_into(s);
    s.alpha = T(alpha);
    s.candidates = candidates;
    s.candidate_samples = candidate_samples;
    return s;
  }
};

/// Every algorithm's settings and the Lemma 3 inputs in one struct, for set-ups and configuration
/// files that choose the algorithm at run time (the runtime layer, the comparison programs). It
/// converts to each algorithm's settings (the fields that algorithm uses; a controller keeps only
/// those), and `lemma3` goes to a Lemma3Diagnostics (lemma3.hpp).
template <class S, int NU>
struct Settings : SamplerSettings<S, NU> {
  S alpha = S(1000);               ///< Tube-MPPI and RMPPI threshold [1000]
  int candidates = 9;              ///< RMPPI: R, odd >= 3 [9]
  int candidate_samples = 64;      ///< RMPPI: samples per candidate free energy [64]
  Lemma3Settings<S> lemma3{};      ///< for Lemma3Diagnostics; no controller reads it

  MppiSettings<S, NU> mppi() const {
    MppiSettings<S, NU> s;
    static_cast<SamplerSettings<S, NU>&>(s) = *this;
    return s;
  }
  TubeMppiSettings<S, NU> tube_mppi() const {
    TubeMppiSettings<S, NU> s;
    static_cast<SamplerSettings<S, NU>&>(s) = *this;
    s.alpha = alpha;
    return s;
  }
  RmppiSettings<S, NU> rmppi() const {
    RmppiSettings<S, NU> s;
    static_cast<SamplerSettings<S, NU>&>(s) = *this;
    s.alpha = alpha;
    s.candidates = candidates;
    s.candidate_samples = candidate_samples;
    return s;
  }
  operator MppiSettings<S, NU>() const { return mppi(); }
  operator TubeMppiSettings<S, NU>() const { return tube_mppi(); }
  operator RmppiSettings<S, NU>() const { return rmppi(); }

  template <class T>
  Settings<T, NU> cast() const {
    Settings<T, NU> s;
    this->cast_sampler_into(s);
    s.alpha = T(alpha);
    s.candidates = candidates;
    s.candidate_samples = candidate_samples;
    s.lemma3 = lemma3.template cast<T>();
    return s;
  }
};

namespace detail {
template <class V>
std::string fmt(const V& v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
inline void fail(const std::string& name, const std::string& got, const std::string& expected) {
  throw std::invalid_argument("rmppi settings: " + name + " = " + got + " is invalid, expected " + expected);
}
}  // namespace detail

/// Throws std::invalid_argument naming the offending setting (the sampler's fields).
template <class S, int NU>
void validate(const SamplerSettings<S, NU>& s) {
  using detail::fail;
  using detail::fmt;
  if (s.samples < 1) fail("samples", fmt(s.samples), ">= 1");
  if (s.horizon < 2) fail("horizon", fmt(s.horizon), ">= 2");
  if (!(s.lambda > S(0)) || !std::isfinite(double(s.lambda))) fail("lambda", fmt(s.lambda), "a finite value > 0");
  if (!(s.beta >= S(0) && s.beta < S(1))) fail("beta", fmt(s.beta), "a value in [0, 1)");
  if (s.threads < 1) fail("threads", fmt(s.threads), ">= 1");
  if (!s.sigma.allFinite() || (s.sigma - s.sigma.transpose()).cwiseAbs().maxCoeff() >
                                   S(1e-12) * (S(1) + s.sigma.cwiseAbs().maxCoeff()))
    fail("sigma", fmt(s.sigma), "a finite symmetric matrix");
  Mat<S, NU, NU> L = Mat<S, NU, NU>::Zero();
  if (!linalg::cholesky<S, NU>(s.sigma, L)) fail("sigma", fmt(s.sigma), "a positive definite matrix");
  for (int i = 0; i < NU; ++i) {
    if (std::isnan(double(s.control_lower(i))) || std::isnan(double(s.control_upper(i))) ||
        s.control_lower(i) > s.control_upper(i))
      fail("control_lower/control_upper", fmt(s.control_lower.transpose()) + " / " + fmt(s.control_upper.transpose()),
           "lower <= upper component-wise");
  }
  if (!s.shift_fill.allFinite()) fail("shift_fill", fmt(s.shift_fill.transpose()), "finite values");
}

namespace detail {
template <class S>
void validate_alpha(S alpha) {
  if (!(alpha > S(0)) || !std::isfinite(double(alpha))) fail("alpha", fmt(alpha), "a finite value > 0");
}
inline void validate_candidates(int candidates, int candidate_samples) {
  if (candidates < 3 || candidates % 2 == 0) fail("candidates", fmt(candidates), "an odd number >= 3 (R)");
  if (candidate_samples < 1) fail("candidate_samples", fmt(candidate_samples), ">= 1");
}
}  // namespace detail

template <class S, int NU>
void validate(const MppiSettings<S, NU>& s) {
  validate(static_cast<const SamplerSettings<S, NU>&>(s));
}
template <class S, int NU>
void validate(const TubeMppiSettings<S, NU>& s) {
  validate(static_cast<const SamplerSettings<S, NU>&>(s));
  detail::validate_alpha(s.alpha);
}
template <class S, int NU>
void validate(const RmppiSettings<S, NU>& s) {
  validate(static_cast<const SamplerSettings<S, NU>&>(s));
  detail::validate_alpha(s.alpha);
  detail::validate_candidates(s.candidates, s.candidate_samples);
}
/// Throws std::invalid_argument naming the offending Lemma 3 input.
template <class S>
void validate(const Lemma3Settings<S>& l) {
  using detail::fail;
  using detail::fmt;
  if (!std::isnan(double(l.alpha)) && !std::isfinite(double(l.alpha)))
    fail("lemma3.alpha", fmt(l.alpha), "a finite value (NaN: the controller's)");
  if (!(l.lipschitz_running >= S(0))) fail("lemma3.lipschitz_running", fmt(l.lipschitz_running), ">= 0");
  if (!(l.lipschitz_terminal >= S(0))) fail("lemma3.lipschitz_terminal", fmt(l.lipschitz_terminal), ">= 0");
  if (std::isnan(double(l.gamma))) fail("lemma3.gamma", fmt(l.gamma), "a number (<= 0: estimate)");
  if (!(l.tracking_constant >= S(1))) fail("lemma3.tracking_constant", fmt(l.tracking_constant), ">= 1");
  if (std::isnan(double(l.mc_error_bound))) fail("lemma3.mc_error_bound", fmt(l.mc_error_bound), "a number (< 0: estimate)");
  if (!(l.mc_error_sigmas > S(0))) fail("lemma3.mc_error_sigmas", fmt(l.mc_error_sigmas), "> 0");
  if (!(l.disturbance_bound >= S(0))) fail("lemma3.disturbance_bound", fmt(l.disturbance_bound), ">= 0");
}

/// Every algorithm's fields and the Lemma 3 inputs (the bundle is then valid for each algorithm).
template <class S, int NU>
void validate(const Settings<S, NU>& s) {
  validate(static_cast<const SamplerSettings<S, NU>&>(s));
  detail::validate_alpha(s.alpha);
  detail::validate_candidates(s.candidates, s.candidate_samples);
  validate(s.lemma3);
}

}  // namespace ccmkit::rmppi
