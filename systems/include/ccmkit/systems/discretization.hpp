#pragma once
// Discrete-time steps of a control-affine system and their Jacobians.
//
// The paper's eq. 1 is x_{t+1} = x_t + (f(x_t) + B(x_t)(u_t + eps_t)) dt + w_t: control-channel
// noise eps_t enters through B, the additive disturbance w_t is applied after the step. Both
// integrators below follow that convention (for RK4 the perturbed control u + eps is held
// constant over the step, as a zero-order hold). The Jacobians are those of the step map with
// respect to x_t and to the applied control (u_t + eps_t); w_t is additive so d/dw = I.

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <ControlAffineSystem Sys>
struct DiscreteJacobians {
  typename Sys::StateMatrix Ad;  // d x_{t+1} / d x_t
  typename Sys::InputMatrix Bd;  // d x_{t+1} / d u_t
};

/// Forward Euler (the paper's eq. 1).
struct ForwardEuler {
  static constexpr const char* name() { return "euler"; }

  template <ControlAffineSystem Sys>
  CCMKIT_HD static typename Sys::State step(const Sys& sys, const typename Sys::State& x,
                                            const typename Sys::Control& u, typename Sys::Scalar dt) {
    return x + dynamics(sys, x, u) * dt;
  }

  template <ControlAffineSystem Sys>
  CCMKIT_HD static DiscreteJacobians<Sys> jacobians(const Sys& sys, const typename Sys::State& x,
                                                    const typename Sys::Control& u, typename Sys::Scalar dt) {
    DiscreteJacobians<Sys> J;
    J.Ad = Sys::StateMatrix::Identity() + dynamics_jacobian_x(sys, x, u) * dt;
    J.Bd = sys.B(x) * dt;
    return J;
  }
};

/// Classical fourth-order Runge-Kutta with the control held over the step.
struct RungeKutta4 {
  static constexpr const char* name() { return "rk4"; }

  template <ControlAffineSystem Sys>
  CCMKIT_HD static typename Sys::State step(const Sys& sys, const typename Sys::State& x,
                                            const typename Sys::Control& u, typename Sys::Scalar dt) {
    using S = typename Sys::Scalar;
    const typename Sys::State k1 = dynamics(sys, x, u);
    const typename Sys::State k2 = dynamics(sys, typename Sys::State(x + S(0.5) * dt * k1), u);
    const typename Sys::State k3 = dynamics(sys, typename Sys::State(x + S(0.5) * dt * k2), u);
    const typename Sys::State k4 = dynamics(sys, typename Sys::State(x + dt * k3), u);
    return x + (dt / S(6)) * (k1 + S(2) * k2 + S(2) * k3 + k4);
  }

  // Chain rule through the four stages: with x_i the stage points, dk_i/dx = J(x_i) dx_i/dx and
  // dk_i/du = J(x_i) dx_i/du + B(x_i).
  template <ControlAffineSystem Sys>
  CCMKIT_HD static DiscreteJacobians<Sys> jacobians(const Sys& sys, const typename Sys::State& x,
                                                    const typename Sys::Control& u, typename Sys::Scalar dt) {
    using S = typename Sys::Scalar;
    using SM = typename Sys::StateMatrix;
    using IM = typename Sys::InputMatrix;
    const SM I = SM::Identity();
    const S h2 = S(0.5) * dt;

    const typename Sys::State k1 = dynamics(sys, x, u);
    const SM k1x = dynamics_jacobian_x(sys, x, u);
    const IM k1u = sys.B(x);

    const typename Sys::State x2 = x + h2 * k1;
    const typename Sys::State k2 = dynamics(sys, x2, u);
    const SM J2 = dynamics_jacobian_x(sys, x2, u);
    const SM k2x = J2 * (I + h2 * k1x);
    const IM k2u = J2 * (h2 * k1u) + sys.B(x2);

    const typename Sys::State x3 = x + h2 * k2;
    const SM J3 = dynamics_jacobian_x(sys, x3, u);
    const SM k3x = J3 * (I + h2 * k2x);
    const IM k3u = J3 * (h2 * k2u) + sys.B(x3);
    const typename Sys::State k3 = dynamics(sys, x3, u);

    const typename Sys::State x4 = x + dt * k3;
    const SM J4 = dynamics_jacobian_x(sys, x4, u);
    const SM k4x = J4 * (I + dt * k3x);
    const IM k4u = J4 * (dt * k3u) + sys.B(x4);

    DiscreteJacobians<Sys> J;
    J.Ad = I + (dt / S(6)) * (k1x + S(2) * k2x + S(2) * k3x + k4x);
    J.Bd = (dt / S(6)) * (k1u + S(2) * k2u + S(2) * k3u + k4u);
    return J;
  }
};

template <class I, class Sys>
concept Integrator = ControlAffineSystem<Sys> &&
    requires(const Sys& sys, const typename Sys::State& x, const typename Sys::Control& u, typename Sys::Scalar dt) {
      { I::step(sys, x, u, dt) } -> std::convertible_to<typename Sys::State>;
      { I::jacobians(sys, x, u, dt) } -> std::convertible_to<DiscreteJacobians<Sys>>;
    };

/// The paper's eq. 1 with either integrator: x_{t+1} = step(x_t, u_t + eps_t) + w_t.
template <class Integ, ControlAffineSystem Sys>
  requires Integrator<Integ, Sys>
CCMKIT_HD inline typename Sys::State disturbed_step(const Sys& sys, const typename Sys::State& x,
                                                    const typename Sys::Control& u,
                                                    const typename Sys::Control& eps,
                                                    const typename Sys::State& w, typename Sys::Scalar dt) {
  return Integ::step(sys, x, typename Sys::Control(u + eps), dt) + w;
}

}  // namespace ccmkit
