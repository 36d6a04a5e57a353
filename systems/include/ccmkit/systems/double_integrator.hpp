#pragma once
// Planar double integrator (the paper's linear system), x = (px, py, vx, vy), u = (ax, ay):
// xdot = (vx, vy, ax, ay), i.e. f = (vx, vy, 0, 0), B = [0; I]. Units: m, m/s, m/s^2.

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct DoubleIntegrator : SystemTypes<S, 4, 2> {
  using T = SystemTypes<S, 4, 2>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = true;
  CCMKIT_HD static constexpr const char* name() { return "double_integrator"; }

  S position_limit = S(10);      // |px|, |py| of the model box [m]
  S velocity_limit = S(10);      // |vx|, |vy| [m/s]
  S acceleration_limit = S(20);  // |ax|, |ay| [m/s^2]

  /// The same system in scalar To (scalar_cast, scalar_cast.hpp); every field above is copied.
  template <class To>
  DoubleIntegrator<To> cast() const {
    DoubleIntegrator<To> r;
    r.position_limit = To(position_limit);
    r.velocity_limit = To(velocity_limit);
    r.acceleration_limit = To(acceleration_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    State r;
    r << x(2), x(3), S(0), S(0);
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& /*x*/) const {
    InputMatrix b = InputMatrix::Zero();
    b(2, 0) = S(1);
    b(3, 1) = S(1);
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& /*x*/) const {
    StateMatrix a = StateMatrix::Zero();
    a(0, 2) = S(1);
    a(1, 3) = S(1);
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
  CCMKIT_HD Annihilator B_perp() const {
    Annihilator p = Annihilator::Zero();
    p(0, 0) = S(1);
    p(1, 1) = S(1);
    return p;
  }
  CCMKIT_HD State state_lower() const { return -state_upper(); }
  CCMKIT_HD State state_upper() const {
    State r;
    r << position_limit, position_limit, velocity_limit, velocity_limit;
    return r;
  }
  CCMKIT_HD Control control_lower() const { return Control::Constant(-acceleration_limit); }
  CCMKIT_HD Control control_upper() const { return Control::Constant(acceleration_limit); }
};

}  // namespace ccmkit
