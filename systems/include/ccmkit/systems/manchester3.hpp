#pragma once
// Manchester & Slotine 3-state system (IEEE TAC 2017, Sec. VI; the paper's nonlinear system):
//   x1' = -x1 + x3,  x2' = x1^2 - x2 - 2 x1 x3 + x3,  x3' = -x2 + u,   B = e3.
// Not feedback linearisable; its linearisation at 0 is stabilisable but not controllable.

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class S>
struct Manchester3 : SystemTypes<S, 3, 1> {
  using T = SystemTypes<S, 3, 1>;
  using typename T::Annihilator;
  using typename T::Control;
  using typename T::InputMatrix;
  using typename T::State;
  using typename T::StateMatrix;
  static constexpr bool kConstantInputMatrix = true;
  CCMKIT_HD static constexpr const char* name() { return "manchester3"; }

  S state_limit = S(10);     // |x_i| of the model box (published initial states reach (9, 9, 9))
  S control_limit = S(100);  // |u|

  /// The same system in scalar To (scalar_cast, scalar_cast.hpp); every field above is copied.
  template <class To>
  Manchester3<To> cast() const {
    Manchester3<To> r;
    r.state_limit = To(state_limit);
    r.control_limit = To(control_limit);
    return r;
  }

  CCMKIT_HD State f(const State& x) const {
    State r;
    r << -x(0) + x(2), x(0) * x(0) - x(1) - S(2) * x(0) * x(2) + x(2), -x(1);
    return r;
  }
  CCMKIT_HD InputMatrix B(const State& /*x*/) const {
    InputMatrix b = InputMatrix::Zero();
    b(2, 0) = S(1);
    return b;
  }
  CCMKIT_HD StateMatrix A(const State& x) const {
    StateMatrix a;
    a << S(-1), S(0), S(1),                                  //
        S(2) * x(0) - S(2) * x(2), S(-1), S(1) - S(2) * x(0),  //
        S(0), S(-1), S(0);
    return a;
  }
  CCMKIT_HD StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
  CCMKIT_HD Annihilator B_perp() const {
    Annihilator p = Annihilator::Zero();
    p(0, 0) = S(1);
    p(1, 1) = S(1);
    return p;
  }
  CCMKIT_HD State state_lower() const { return State::Constant(-state_limit); }
  CCMKIT_HD State state_upper() const { return State::Constant(state_limit); }
  CCMKIT_HD Control control_lower() const { return Control::Constant(-control_limit); }
  CCMKIT_HD Control control_upper() const { return Control::Constant(control_limit); }
};

}  // namespace ccmkit
