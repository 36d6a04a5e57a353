#pragma once
// Plain settings structs of the MPPI family and their validation (the per-step report is in
// step_report.hpp).

#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ccmkit/rmppi/model.hpp"

namespace ccmkit::rmppi {

/// Inputs of Lemma 3's right-hand side (how each is obtained is written next to it).
template <class S>
struct Lemma3Settings {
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
  ///  <= 0: estimate it every step from the AIS rollouts (iLQG, any feedback): gamma_hat = max over
  ///       rollouts and t of (||x_t - x*_t|| / ||x_0 - x*_0||)^(1/t); this is an empirical estimate
  ///       on the sampled trajectories, not a guarantee (the paper: iLQG has none). When
  ///       x_0 = x*_0 the previous estimate is kept (initially 1).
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
};

/// Settings shared by MPPI, Tube-MPPI and RMPPI (defaults in brackets).
template <class S, int NU>
struct Settings {
  using Control = Vec<S, NU>;
  int samples = 1024;              ///< N rollouts per iteration [1024]
  int horizon = 50;                ///< T steps per rollout [50]; dt is the model's
  S lambda = S(1);                 ///< temperature lambda > 0 [1]: weights exp(-S/lambda)
  Mat<S, NU, NU> sigma = Mat<S, NU, NU>::Identity();  ///< covariance Sigma of eps_t ~ N(0, Sigma) [I]
  /// beta in [0, 1) [0]: control-cost smoothing; the likelihood-ratio term is scaled by
  /// lambda (1 - beta) in MPPI, S_real, S_hat and the candidates (Algorithms 2, 3) and by lambda in
  /// the RMPPI nominal cost (Algorithm 2). beta = 0 is the exact importance-sampling weight.
  S beta = S(0);
  S alpha = S(1000);               ///< free-energy threshold alpha > 0 (Tube-MPPI, RMPPI) [1000]
  int candidates = 9;              ///< R, odd >= 3 (RMPPI line search) [9]
  int candidate_samples = 64;      ///< samples per candidate free energy (RMPPI) [64]
  Control control_lower = Control::Constant(-std::numeric_limits<S>::infinity());  ///< intersected
  Control control_upper = Control::Constant(std::numeric_limits<S>::infinity());   ///< with the model's box
  Control shift_fill = Control::Zero();  ///< u_{T-1} after a shift (Algorithm 3: 0) [0]
  std::uint64_t seed = 0;          ///< noise key (philox.hpp) [0]
  int threads = 1;                 ///< CPU worker threads [1]
  Lemma3Settings<S> lemma3{};
};

/// The same settings in scalar T (e.g. a double set-up for the float GPU controllers). Every field
/// is copied by name: a new field of Settings or Lemma3Settings must be added here.
template <class T, class S, int NU>
Settings<T, NU> cast_settings(const Settings<S, NU>& d) {
  Settings<T, NU> s;
  s.samples = d.samples;
  s.horizon = d.horizon;
  s.lambda = T(d.lambda);
  s.sigma = d.sigma.template cast<T>();
  s.beta = T(d.beta);
  s.alpha = T(d.alpha);
  s.candidates = d.candidates;
  s.candidate_samples = d.candidate_samples;
  s.control_lower = d.control_lower.template cast<T>();
  s.control_upper = d.control_upper.template cast<T>();
  s.shift_fill = d.shift_fill.template cast<T>();
  s.seed = d.seed;
  s.threads = d.threads;
  s.lemma3.lipschitz_running = T(d.lemma3.lipschitz_running);
  s.lemma3.lipschitz_terminal = T(d.lemma3.lipschitz_terminal);
  s.lemma3.gamma = T(d.lemma3.gamma);
  s.lemma3.tracking_constant = T(d.lemma3.tracking_constant);
  s.lemma3.mc_error_bound = T(d.lemma3.mc_error_bound);
  s.lemma3.mc_error_sigmas = T(d.lemma3.mc_error_sigmas);
  s.lemma3.disturbance_bound = T(d.lemma3.disturbance_bound);
  return s;
}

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

/// Throws std::invalid_argument naming the offending setting.
template <class S, int NU>
void validate(const Settings<S, NU>& s) {
  using detail::fail;
  using detail::fmt;
  if (s.samples < 1) fail("samples", fmt(s.samples), ">= 1");
  if (s.horizon < 2) fail("horizon", fmt(s.horizon), ">= 2");
  if (!(s.lambda > S(0)) || !std::isfinite(double(s.lambda))) fail("lambda", fmt(s.lambda), "a finite value > 0");
  if (!(s.beta >= S(0) && s.beta < S(1))) fail("beta", fmt(s.beta), "a value in [0, 1)");
  if (!(s.alpha > S(0)) || !std::isfinite(double(s.alpha))) fail("alpha", fmt(s.alpha), "a finite value > 0");
  if (s.candidates < 3 || s.candidates % 2 == 0) fail("candidates", fmt(s.candidates), "an odd number >= 3 (R)");
  if (s.candidate_samples < 1) fail("candidate_samples", fmt(s.candidate_samples), ">= 1");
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
  const auto& l = s.lemma3;
  if (!(l.lipschitz_running >= S(0))) fail("lemma3.lipschitz_running", fmt(l.lipschitz_running), ">= 0");
  if (!(l.lipschitz_terminal >= S(0))) fail("lemma3.lipschitz_terminal", fmt(l.lipschitz_terminal), ">= 0");
  if (std::isnan(double(l.gamma))) fail("lemma3.gamma", fmt(l.gamma), "a number (<= 0: estimate)");
  if (!(l.tracking_constant >= S(1))) fail("lemma3.tracking_constant", fmt(l.tracking_constant), ">= 1");
  if (std::isnan(double(l.mc_error_bound))) fail("lemma3.mc_error_bound", fmt(l.mc_error_bound), "a number (< 0: estimate)");
  if (!(l.mc_error_sigmas > S(0))) fail("lemma3.mc_error_sigmas", fmt(l.mc_error_sigmas), "> 0");
  if (!(l.disturbance_bound >= S(0))) fail("lemma3.disturbance_bound", fmt(l.disturbance_bound), ">= 0");
}

}  // namespace ccmkit::rmppi
