#pragma once
// Discrete-time models: x_{t+1} = step(x_t, u_t), with Jacobians (A_t, B_t) of the step map.
//
// iLQG, and every controller that only needs to roll a model forward, works on this concept rather
// than on a continuous-time system, so a model that is not control affine (a car with nonlinear
// tyres, a learned network) fits the same solvers. DiscretizedSystem turns any control-affine system
// plus an integrator and a time step into such a model.

#include <concepts>
#include <utility>

#include "ccmkit/systems/discretization.hpp"

namespace ccmkit {

template <class Model>
struct StepJacobians {
  Mat<typename Model::Scalar, Model::kNX, Model::kNX> A;  // d x_{t+1} / d x_t
  Mat<typename Model::Scalar, Model::kNX, Model::kNU> B;  // d x_{t+1} / d u_t
};

/// A discrete-time model with compile-time dimensions and a step map with Jacobians.
template <class M>
concept DiscreteModel = requires(const M& m, const typename M::State& x, const typename M::Control& u) {
  typename M::Scalar;
  { M::kNX } -> std::convertible_to<int>;
  { M::kNU } -> std::convertible_to<int>;
  { m.step(x, u) } -> std::convertible_to<typename M::State>;
  { m.jacobians(x, u) } -> std::convertible_to<StepJacobians<M>>;
};

/// A control-affine system discretised with an integrator (ForwardEuler, RungeKutta4) and step dt [s].
template <ControlAffineSystem Sys, class Integ = ForwardEuler>
  requires Integrator<Integ, Sys>
struct DiscretizedSystem {
  using System = Sys;
  using Scalar = typename Sys::Scalar;
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  static constexpr int kNX = Sys::kNX;
  static constexpr int kNU = Sys::kNU;

  Sys system{};
  Scalar dt = Scalar(0.02);

  /// The same model in scalar To (scalar_cast, scalar_cast.hpp): the system's cast and dt.
  template <class To, class ToSys = decltype(std::declval<const Sys&>().template cast<To>())>
  DiscretizedSystem<ToSys, Integ> cast() const {
    DiscretizedSystem<ToSys, Integ> r;
    r.system = system.template cast<To>();
    r.dt = To(dt);
    return r;
  }

  CCMKIT_HD State step(const State& x, const Control& u) const { return Integ::step(system, x, u, dt); }
  CCMKIT_HD StepJacobians<DiscretizedSystem> jacobians(const State& x, const Control& u) const {
    const DiscreteJacobians<Sys> J = Integ::jacobians(system, x, u, dt);
    return {J.Ad, J.Bd};
  }
  CCMKIT_HD Control control_lower() const { return system.control_lower(); }
  CCMKIT_HD Control control_upper() const { return system.control_upper(); }
};

}  // namespace ccmkit
