#pragma once
// PVTOL (planar quadrotor), the standard CCM benchmark (Singh et al., IJRR 2019):
//   x = (px, pz, phi, vx, vz, phidot), body-frame velocities, u = (u1, u2) rotor thrusts [N].
//   f = (vx cos phi - vz sin phi, vx sin phi + vz cos phi, phidot,
//        vz phidot - g sin phi, -vx phidot - g cos phi, 0),
//   B rows 5-6 = [1/m, 1/m; l/J, -l/J], other rows 0.
// Hover: u1 = u2 = m g / 2.

#include <cmath>

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct Pvtol : SystemTypes<S, 6, 2> {
  using T = SystemTypes<S, 6, 2>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = true;
  CCMKIT_HD static constexpr const char* name() { return "pvtol"; }

  S mass = S(0.486);       // m [kg]
  S inertia = S(0.00383);  // J [kg m^2]
  S arm = S(0.25);         // l [m]
  S gravity = S(9.81);     // g [m/s^2]
  S position_limit = S(10);
  S phi_limit = S(1.0471975511965976);     // pi/3 (synthesis box)
  S phidot_limit = S(1.0471975511965976);  // pi/3
  S vx_limit = S(2);
  S vz_limit = S(1);

  /// The same system in scalar To (scalar_cast, scalar_cast.hpp); every field above is copied.
  template <class To>
  Pvtol<To> cast() const {
    Pvtol<To> r;
    r.mass = To(mass);
    r.inertia = To(inertia);
    r.arm = To(arm);
    r.gravity = To(gravity);
    r.position_limit = To(position_limit);
    r.phi_limit = To(phi_limit);
    r.phidot_limit = To(phidot_limit);
    r.vx_limit = To(vx_limit);
    r.vz_limit = To(vz_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    using std::cos;
    using std::sin;
    const S c = cos(x(2)), s = sin(x(2));
    State r;
    r << x(3) * c - x(4) * s, x(3) * s + x(4) * c, x(5), x(4) * x(5) - gravity * s,
        -x(3) * x(5) - gravity * c, S(0);
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& /*x*/) const {
    InputMatrix b = InputMatrix::Zero();
    b(4, 0) = S(1) / mass;
    b(4, 1) = S(1) / mass;
    b(5, 0) = arm / inertia;
    b(5, 1) = -arm / inertia;
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& x) const {
    using std::cos;
    using std::sin;
    const S c = cos(x(2)), s = sin(x(2));
    StateMatrix a = StateMatrix::Zero();
    a(0, 2) = -x(3) * s - x(4) * c;
    a(0, 3) = c;
    a(0, 4) = -s;
    a(1, 2) = x(3) * c - x(4) * s;
    a(1, 3) = s;
    a(1, 4) = c;
    a(2, 5) = S(1);
    a(3, 2) = -gravity * c;
    a(3, 4) = x(5);
    a(3, 5) = x(4);
    a(4, 2) = gravity * s;
    a(4, 3) = -x(5);
    a(4, 5) = -x(3);
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
  // B spans the (vz, phidot) plane, so the first four unit vectors annihilate it.
  CCMKIT_HD Annihilator B_perp() const {
    Annihilator p = Annihilator::Zero();
    for (int i = 0; i < 4; ++i) p(i, i) = S(1);
    return p;
  }
  CCMKIT_HD State state_lower() const { return -state_upper(); }
  CCMKIT_HD State state_upper() const {
    State r;
    r << position_limit, position_limit, phi_limit, vx_limit, vz_limit, phidot_limit;
    return r;
  }
  // Thrust per rotor in [0.1 m g, 2 m g].
  CCMKIT_HD Control control_lower() const { return Control::Constant(S(0.1) * mass * gravity); }
  CCMKIT_HD Control control_upper() const { return Control::Constant(S(2) * mass * gravity); }
  CCMKIT_HD Control hover_control() const { return Control::Constant(S(0.5) * mass * gravity); }
};

}  // namespace ccmkit
