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
// systems/ are discretised by DiscretizedSystem<Sys, Integrator> (systems/discrete_model.hpp; the
// same type ilqg linearises), which is the paper's eq. 1 with w = 0:
// step(x, u + eps) = x + (f(x) + B(x)(u + eps)) dt for ForwardEuler (RK4 also offered).
// Every DiscreteModel of systems/discrete_model.hpp with control_lower/upper is a RolloutModel.
// The feedback concepts that go with it are in feedback.hpp.

#include <concepts>
#include <stdexcept>
#include <string>

#include "ccmkit/systems/discrete_model.hpp"
#include "ccmkit/systems/discretization.hpp"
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

}  // namespace ccmkit::rmppi
