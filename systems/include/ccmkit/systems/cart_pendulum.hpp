#pragma once
// Inverted pendulum on a cart with the cart's acceleration as the input (the pendulum model of
// Astrom and Furuta, "Swinging up a pendulum by energy control", Automatica 2000; point mass on a
// massless rod): the input matrix depends on the state.
//   x = (theta, omega): angle from the upright [rad] (positive in the direction the cart's
//       acceleration pushes negative) and angular rate [rad/s];
//   u = a: horizontal acceleration of the pivot (the cart) [m/s^2];
//   theta' = omega,   omega' = (g sin theta - a cos theta) / l,
//   f = (omega, g sin(theta) / l),  B(x) = (0, -cos(theta) / l),  d(B u)/dx = [[0, 0], [u sin(theta) / l, 0]].
// B(x) vanishes at theta = +-pi/2 (a horizontal rod cannot be driven by a horizontal pivot force);
// the model box keeps |theta| <= pi/3, where |B| >= 1/(2 l). B always points along omega, so
// B_perp = (1, 0) annihilates it everywhere (B_perp(x) below; it happens to be constant).
// Upright (theta = omega = 0) is an unstable equilibrium with a = 0.
// Known to the offline tools (ccmkit synthesize / verify --system cart_pendulum) and usable with
// the CCM feedback and the CPU controllers; not in the runtime registry (builtin_systems.hpp lists
// constant-input systems, which the run-time controllers and the GPU layers instantiate).

#include <cmath>

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct CartPendulum : SystemTypes<S, 2, 1> {
  using T = SystemTypes<S, 2, 1>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = false;
  CCMKIT_HD static constexpr const char* name() { return "cart_pendulum"; }

  S gravity = S(9.81);   // g [m/s^2]
  S length = S(0.5);     // l [m], pivot to the point mass
  S angle_limit = S(1.0471975511965976);  // |theta| <= pi/3 (model box)
  S rate_limit = S(3);   // |omega| <= 3 rad/s
  S accel_limit = S(30); // |a| <= 30 m/s^2

  /// The same system in scalar To (scalar_cast, scalar_cast.hpp); every field above is copied.
  template <class To>
  CartPendulum<To> cast() const {
    CartPendulum<To> r;
    r.gravity = To(gravity);
    r.length = To(length);
    r.angle_limit = To(angle_limit);
    r.rate_limit = To(rate_limit);
    r.accel_limit = To(accel_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    using std::sin;
    State r;
    r << x(1), gravity * sin(x(0)) / length;
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& x) const {
    using std::cos;
    InputMatrix b;
    b << S(0), -cos(x(0)) / length;
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& x) const {
    using std::cos;
    StateMatrix a;
    a << S(0), S(1), gravity * cos(x(0)) / length, S(0);
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& x, const Control& u) const {
    using std::sin;
    StateMatrix d = StateMatrix::Zero();
    d(1, 0) = u(0) * sin(x(0)) / length;
    return d;
  }
  /// Orthonormal annihilator of B(x): B_perp(x)^T B(x) = 0 (the same for every x here).
  CCMKIT_HD Annihilator B_perp(const State& /*x*/) const {
    Annihilator p;
    p << S(1), S(0);
    return p;
  }
  CCMKIT_HD State state_lower() const { return -state_upper(); }
  CCMKIT_HD State state_upper() const {
    State r;
    r << angle_limit, rate_limit;
    return r;
  }
  CCMKIT_HD Control control_lower() const { return Control::Constant(-accel_limit); }
  CCMKIT_HD Control control_upper() const { return Control::Constant(accel_limit); }
};

}  // namespace ccmkit
