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
// Every DiscreteModel of systems/discrete_model.hpp with control_lower/upper is a RolloutModel.

#include <concepts>
#include <stdexcept>
#include <string>

#include "ccmkit/systems/discrete_model.hpp"
#include "ccmkit/systems/discretization.hpp"
#include "ccmkit/systems/feedback.hpp"
#include "ccmkit/systems/small_linalg.hpp"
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

/// A control-affine system of systems/ discretised with ForwardEuler (paper eq. 1) or RungeKutta4:
/// the foundation's DiscretizedSystem (members `system`, `dt`), which is also what ilqg linearises.
template <ControlAffineSystem Sys, class Integ = ForwardEuler>
  requires Integrator<Integ, Sys>
using ControlAffineModel = DiscretizedSystem<Sys, Integ>;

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

}  // namespace ccmkit::rmppi
