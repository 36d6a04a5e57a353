#pragma once
// Flexible-link (single-link, flexible-joint) robot:
//   x1' = x2,  x2' = (m g l / I) sin x1 - (sigma / I)(x1 - x3),
//   x3' = x4,  x4' = (sigma / J)(x1 - x3) - (b / J) x4 + u / J.
// Published CCM: lambda = 2.5, W polynomial in x1 of degree 2; |u| <= 35.

#include <cmath>

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct FlexibleLink : SystemTypes<S, 4, 1> {
  using T = SystemTypes<S, 4, 1>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = true;
  CCMKIT_HD static constexpr const char* name() { return "flexible_link"; }

  S mass = S(1);                 // m [kg]
  S length = S(1);               // l [m]
  S link_inertia = S(4) / S(3);  // I [kg m^2]
  S stiffness = S(100);          // sigma [N m / rad]
  S motor_inertia = S(1);        // J [kg m^2]
  S damping = S(1);              // b [N m s / rad]
  S gravity = S(9.81);           // g [m/s^2]
  S angle_limit = S(3.141592653589793);  // |x1|, |x3| <= pi
  S rate_limit = S(5);                   // |x2|, |x4| <= 5
  S torque_limit = S(35);                // |u| <= 35

  /// The same system in scalar To (scalar_cast, scalar_cast.hpp); every field above is copied.
  template <class To>
  FlexibleLink<To> cast() const {
    FlexibleLink<To> r;
    r.mass = To(mass);
    r.length = To(length);
    r.link_inertia = To(link_inertia);
    r.stiffness = To(stiffness);
    r.motor_inertia = To(motor_inertia);
    r.damping = To(damping);
    r.gravity = To(gravity);
    r.angle_limit = To(angle_limit);
    r.rate_limit = To(rate_limit);
    r.torque_limit = To(torque_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    using std::sin;
    State r;
    r << x(1), mass * gravity * length / link_inertia * sin(x(0)) - stiffness / link_inertia * (x(0) - x(2)),
        x(3), stiffness / motor_inertia * (x(0) - x(2)) - damping / motor_inertia * x(3);
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& /*x*/) const {
    InputMatrix b = InputMatrix::Zero();
    b(3, 0) = S(1) / motor_inertia;
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& x) const {
    using std::cos;
    StateMatrix a = StateMatrix::Zero();
    a(0, 1) = S(1);
    a(1, 0) = mass * gravity * length / link_inertia * cos(x(0)) - stiffness / link_inertia;
    a(1, 2) = stiffness / link_inertia;
    a(2, 3) = S(1);
    a(3, 0) = stiffness / motor_inertia;
    a(3, 2) = -stiffness / motor_inertia;
    a(3, 3) = -damping / motor_inertia;
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
  CCMKIT_HD Annihilator B_perp() const {
    Annihilator p = Annihilator::Zero();
    for (int i = 0; i < 3; ++i) p(i, i) = S(1);
    return p;
  }
  CCMKIT_HD State state_lower() const { return -state_upper(); }
  CCMKIT_HD State state_upper() const {
    State r;
    r << angle_limit, rate_limit, angle_limit, rate_limit;
    return r;
  }
  CCMKIT_HD Control control_lower() const { return Control::Constant(-torque_limit); }
  CCMKIT_HD Control control_upper() const { return Control::Constant(torque_limit); }
};

}  // namespace ccmkit
