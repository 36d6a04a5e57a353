#pragma once
// 10-state quadrotor with thrust and Euler angles as states (the model of Singh et al., "Robust
// online motion planning via contraction theory and convex optimization", ICRA 2017):
//   x = (px, py, pz, vx, vy, vz, tau, roll, pitch, yaw): position and velocity in a world frame
//       with z pointing DOWN (gravity +g along z) [m, m/s], mass-normalised collective thrust
//       tau [m/s^2], roll-pitch-yaw angles of the rotation R = Rx(roll) Ry(pitch) Rz(yaw) [rad];
//   u = (d tau/dt, d roll/dt, d pitch/dt, d yaw/dt): thrust rate [m/s^3] and Euler-angle rates
//       [rad/s] (body rates follow from the Euler-rate kinematics in the inner loop);
//   p' = v,  v' = g e_z - tau b(roll, pitch),  (tau, roll, pitch, yaw)' = u,
//   b = R e_z = (sin pitch, -cos pitch sin roll, cos pitch cos roll)  (independent of yaw).
// B = [0_{6x4}; I_4] is constant. Hover: tau = g, angles 0, u = 0.
// Not in the runtime registry (builtin_systems.hpp): the offline synthesiser and certifier use it
// (ccmkit synthesize / verify --system quadrotor10).

#include <cmath>

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct Quadrotor10 : SystemTypes<S, 10, 4> {
  using T = SystemTypes<S, 10, 4>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = true;
  CCMKIT_HD static constexpr const char* name() { return "quadrotor10"; }

  S gravity = S(9.81);        // g [m/s^2]
  S position_limit = S(10);   // |p_i| [m] (the conditions do not depend on position)
  S velocity_limit = S(1.5);  // |v_i| [m/s] (the conditions do not depend on velocity either)
  S thrust_min = S(0.5 * 9.81), thrust_max = S(2.0 * 9.81);  // tau range [m/s^2]
  S tilt_limit = S(0.7853981633974483);  // |roll|, |pitch| <= pi/4
  S yaw_limit = S(3.141592653589793);
  S thrust_rate_limit = S(30);  // |d tau/dt| [m/s^3]
  S angle_rate_limit = S(3);    // |Euler-angle rates| [rad/s]

  template <class To>
  Quadrotor10<To> cast() const {
    Quadrotor10<To> r;
    r.gravity = To(gravity);
    r.position_limit = To(position_limit);
    r.velocity_limit = To(velocity_limit);
    r.thrust_min = To(thrust_min);
    r.thrust_max = To(thrust_max);
    r.tilt_limit = To(tilt_limit);
    r.yaw_limit = To(yaw_limit);
    r.thrust_rate_limit = To(thrust_rate_limit);
    r.angle_rate_limit = To(angle_rate_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    using std::cos;
    using std::sin;
    const S cr = cos(x(7)), sr = sin(x(7)), cp = cos(x(8)), sp = sin(x(8));
    State r = State::Zero();
    r(0) = x(3);
    r(1) = x(4);
    r(2) = x(5);
    r(3) = -x(6) * sp;
    r(4) = x(6) * cp * sr;
    r(5) = gravity - x(6) * cp * cr;
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& /*x*/) const {
    InputMatrix b = InputMatrix::Zero();
    for (int i = 0; i < 4; ++i) b(6 + i, i) = S(1);
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& x) const {
    using std::cos;
    using std::sin;
    const S cr = cos(x(7)), sr = sin(x(7)), cp = cos(x(8)), sp = sin(x(8));
    const S tau = x(6);
    StateMatrix a = StateMatrix::Zero();
    a(0, 3) = a(1, 4) = a(2, 5) = S(1);
    // v' = g e_z - tau b: columns tau, roll, pitch.
    a(3, 6) = -sp;
    a(4, 6) = cp * sr;
    a(5, 6) = -cp * cr;
    a(4, 7) = tau * cp * cr;
    a(5, 7) = tau * cp * sr;
    a(3, 8) = -tau * cp;
    a(4, 8) = -tau * sp * sr;
    a(5, 8) = tau * sp * cr;
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
  // B spans the (tau, roll, pitch, yaw) coordinates: the first six unit vectors annihilate it.
  CCMKIT_HD Annihilator B_perp() const {
    Annihilator p = Annihilator::Zero();
    for (int i = 0; i < 6; ++i) p(i, i) = S(1);
    return p;
  }
  CCMKIT_HD State state_lower() const {
    State r;
    r << -position_limit, -position_limit, -position_limit, -velocity_limit, -velocity_limit, -velocity_limit, thrust_min,
        -tilt_limit, -tilt_limit, -yaw_limit;
    return r;
  }
  CCMKIT_HD State state_upper() const {
    State r;
    r << position_limit, position_limit, position_limit, velocity_limit, velocity_limit, velocity_limit, thrust_max,
        tilt_limit, tilt_limit, yaw_limit;
    return r;
  }
  CCMKIT_HD Control control_lower() const {
    Control c;
    c << -thrust_rate_limit, -angle_rate_limit, -angle_rate_limit, -angle_rate_limit;
    return c;
  }
  CCMKIT_HD Control control_upper() const { return -control_lower(); }
  CCMKIT_HD Control hover_control() const { return Control::Zero(); }
};

}  // namespace ccmkit
