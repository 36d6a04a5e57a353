#pragma once
// Kinematic car: x = (px, py, theta, v), u = (omega, a):
//   f = (v cos theta, v sin theta, 0, 0),  B = [0 0; 0 0; 1 0; 0 1].  Speed box v in [1, 2].

#include <cmath>

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct KinematicCar : SystemTypes<S, 4, 2> {
  using T = SystemTypes<S, 4, 2>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = true;
  CCMKIT_HD static constexpr const char* name() { return "kinematic_car"; }

  S position_limit = S(10);             // |px|, |py| [m]
  S heading_limit = S(3.141592653589793);  // |theta| [rad]
  S speed_min = S(1), speed_max = S(2);  // v [m/s]
  S yaw_rate_limit = S(3);               // |omega| [rad/s]
  S acceleration_limit = S(3);           // |a| [m/s^2]

  /// The same system in scalar To (scalar_cast, scalar_cast.hpp); every field above is copied.
  template <class To>
  KinematicCar<To> cast() const {
    KinematicCar<To> r;
    r.position_limit = To(position_limit);
    r.heading_limit = To(heading_limit);
    r.speed_min = To(speed_min);
    r.speed_max = To(speed_max);
    r.yaw_rate_limit = To(yaw_rate_limit);
    r.acceleration_limit = To(acceleration_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    using std::cos;
    using std::sin;
    State r;
    r << x(3) * cos(x(2)), x(3) * sin(x(2)), S(0), S(0);
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& /*x*/) const {
    InputMatrix b = InputMatrix::Zero();
    b(2, 0) = S(1);
    b(3, 1) = S(1);
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& x) const {
    using std::cos;
    using std::sin;
    StateMatrix a = StateMatrix::Zero();
    a(0, 2) = -x(3) * sin(x(2));
    a(0, 3) = cos(x(2));
    a(1, 2) = x(3) * cos(x(2));
    a(1, 3) = sin(x(2));
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
  CCMKIT_HD Annihilator B_perp() const {
    Annihilator p = Annihilator::Zero();
    p(0, 0) = S(1);
    p(1, 1) = S(1);
    return p;
  }
  CCMKIT_HD State state_lower() const {
    State r;
    r << -position_limit, -position_limit, -heading_limit, speed_min;
    return r;
  }
  CCMKIT_HD State state_upper() const {
    State r;
    r << position_limit, position_limit, heading_limit, speed_max;
    return r;
  }
  CCMKIT_HD Control control_lower() const {
    Control r;
    r << -yaw_rate_limit, -acceleration_limit;
    return r;
  }
  CCMKIT_HD Control control_upper() const { return -control_lower(); }
};

}  // namespace ccmkit
