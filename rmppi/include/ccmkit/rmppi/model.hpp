#pragma once
// What the MPPI samplers roll out: a discrete-time model and a tracking feedback.
//
// RolloutModel (the concept every sampler is written against) is any small, trivially copyable
// type with
//   Scalar, State (= Vec<Scalar, kNX>), Control (= Vec<Scalar, kNU>), kNX, kNU,
//   CCMKIT_HD State   step(const State& x, const Control& u) const;  // x_{t+1} = step(x_t, u_t)
//   CCMKIT_HD Control control_lower() const, control_upper() const;  // actuator box
// `u` is the control actually applied over the step (the sampler has already added the noise
// and the feedback and clamped to the box). General discrete-time models (a racing car with
// tyre forces, a differential drive) implement step() directly; the control-affine models of
// systems/ are wrapped by ControlAffineModel<Sys, Integrator>, which is the paper's eq. 1 with
// w = 0: step(x, u + eps) = x + (f(x) + B(x)(u + eps)) dt for ForwardEuler (RK4 also offered).

#include <concepts>
#include <stdexcept>
#include <string>

#include "ccmkit/systems/discretization.hpp"
#include "ccmkit/systems/feedback.hpp"
#include "ccmkit/systems/system.hpp"

namespace ccmkit::rmppi {

template <class M>
concept RolloutModel = requires(const M& m, const typename M::State& x, const typename M::Control& u) {
  typename M::Scalar;
  { M::kNX } -> std::convertible_to<int>;
  { M::kNU } -> std::convertible_to<int>;
  requires std::same_as<typename M::State, Vec<typename M::Scalar, M::kNX>>;
  requires std::same_as<typename M::Control, Vec<typename M::Scalar, M::kNU>>;
  { m.step(x, u) } -> std::convertible_to<typename M::State>;
  { m.control_lower() } -> std::convertible_to<typename M::Control>;
  { m.control_upper() } -> std::convertible_to<typename M::Control>;
};

/// A control-affine system of systems/ discretised with ForwardEuler (paper eq. 1) or RungeKutta4.
template <ControlAffineSystem Sys, class Integ = ForwardEuler>
  requires Integrator<Integ, Sys>
struct ControlAffineModel {
  using System = Sys;
  using IntegratorType = Integ;
  using Scalar = typename Sys::Scalar;
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  static constexpr int kNX = Sys::kNX;
  static constexpr int kNU = Sys::kNU;

  Sys sys{};
  Scalar dt = Scalar(0.02);  // step length [s]

  CCMKIT_HD State step(const State& x, const Control& u) const { return Integ::step(sys, x, u, dt); }
  CCMKIT_HD Control control_lower() const { return sys.control_lower(); }
  CCMKIT_HD Control control_upper() const { return sys.control_upper(); }
};

/// A tracking feedback usable inside rollouts of model M: fb(t, x, x_nom, u_nom) returns the
/// correction ADDED to u_nom (systems/feedback.hpp). For M = ControlAffineModel<Sys, I>, every
/// TrackingFeedback<FB, Sys> (ilqg::GainScheduleFeedback, the ccm module's feedback, ZeroFeedback)
/// satisfies it. t is the time index inside the horizon (0 = the current step).
template <class FB, class M>
concept RolloutFeedback = RolloutModel<M> &&
    requires(const FB& fb, int t, const typename M::State& x, const typename M::Control& u) {
      { fb(t, x, x, u) } -> std::convertible_to<typename M::Control>;
    };

/// No feedback, for any RolloutModel.
template <RolloutModel M>
struct NoFeedback {
  CCMKIT_HD typename M::Control operator()(int /*t*/, const typename M::State& /*x*/,
                                           const typename M::State& /*x_nom*/,
                                           const typename M::Control& /*u_nom*/) const {
    return M::Control::Zero();
  }
};

/// Small dense linear algebra that also runs in device code (Eigen's decompositions do not).
/// Cholesky A = L L^T of a symmetric matrix; returns false unless A is positive definite.
template <class S, int N>
CCMKIT_HD inline bool cholesky_lower(const Mat<S, N, N>& A, Mat<S, N, N>& L) {
  using std::sqrt;
  L.setZero();
  for (int j = 0; j < N; ++j) {
    S d = A(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > S(0))) return false;  // also rejects NaN
    L(j, j) = sqrt(d);
    for (int i = j + 1; i < N; ++i) {
      S s = A(i, j);
      for (int k = 0; k < j; ++k) s -= L(i, k) * L(j, k);
      L(i, j) = s / L(j, j);
    }
  }
  return true;
}

/// A^{-1} from the Cholesky factor L of A (A = L L^T): solve L Y = I, then L^T X = Y.
template <class S, int N>
CCMKIT_HD inline Mat<S, N, N> spd_inverse_from_cholesky(const Mat<S, N, N>& L) {
  Mat<S, N, N> Y = Mat<S, N, N>::Zero();
  for (int c = 0; c < N; ++c) {
    for (int i = 0; i < N; ++i) {
      S s = (i == c) ? S(1) : S(0);
      for (int k = 0; k < i; ++k) s -= L(i, k) * Y(k, c);
      Y(i, c) = s / L(i, i);
    }
  }
  Mat<S, N, N> X = Mat<S, N, N>::Zero();
  for (int c = 0; c < N; ++c) {
    for (int i = N - 1; i >= 0; --i) {
      S s = Y(i, c);
      for (int k = i + 1; k < N; ++k) s -= L(k, i) * X(k, c);
      X(i, c) = s / L(i, i);
    }
  }
  return X;
}

}  // namespace ccmkit::rmppi
