#pragma once
// The tracking-feedback convention shared by ilqg/, ccm/ and rmppi/.
//
// A tracking feedback returns the correction k that is ADDED to the nominal control:
//   u = u_nom + k(t, x, x_nom, u_nom),
// where x is the actual (real) state, x_nom the nominal state at the same time index t and
// u_nom the nominal control applied there. Implementations are small, trivially copyable objects
// whose call operator is __host__ __device__, so RMPPI evaluates the very same code inside its CPU
// and GPU rollouts. Feedback never saturates the total control itself unless it says so; the
// caller clamps u to the actuator box.
// How the MPPI family evaluates such laws inside rollouts, and the providers that update them along
// the nominal trajectory on the CPU and the GPU, are in rmppi/feedback.hpp (the one header of the
// feedback concepts; the zero law is rmppi::NoFeedback).

#include <concepts>

#include "ccmkit/systems/system.hpp"

namespace ccmkit {

template <class FB, class Sys>
concept TrackingFeedback = ControlAffineSystem<Sys> &&
    requires(const FB& fb, int t, const typename Sys::State& x, const typename Sys::State& x_nom,
             const typename Sys::Control& u_nom) {
      { fb(t, x, x_nom, u_nom) } -> std::convertible_to<typename Sys::Control>;
    };

}  // namespace ccmkit
