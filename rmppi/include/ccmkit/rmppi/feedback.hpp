#pragma once
// The tracking-feedback concepts of the MPPI family, for both back ends (one header, in the spirit
// of Crocoddyl's *-base.hpp files). Three levels:
//
//   1. A feedback LAW: fb(t, x, x_nom, u_nom) returns the correction k ADDED to the nominal control,
//      u = u_nom + k. The convention is systems/feedback.hpp's TrackingFeedback<FB, Sys> (stated
//      there so that ilqg/ and ccm/, which sit below rmppi/, can implement it); here it is
//      RolloutFeedback<FB, M>, the same law over the discrete-time RolloutModel the samplers roll
//      out. Laws are small, trivially copyable and CCMKIT_HD: the rollouts of the CPU loops and of
//      the GPU kernels evaluate the same object.
//   2. A CPU feedback PROVIDER, FeedbackProvider<P, M>: owns whatever the law needs (gain schedules)
//      and recomputes it along the nominal trajectory before every sampling pass (update), then
//      hands the law to the rollouts (feedback()). FixedFeedback<FB> wraps a law that needs no
//      update (none, a fixed gain, CCM).
//   3. A GPU feedback PROVIDER, GpuFeedbackProvider<P, M>: the same role with device memory. A host
//      object with allocate(T) (device memory for horizon T) and view() (a view passed to the
//      kernels by value: plain data and device pointers, bitwise copyable). The view has
//        __device__ bool update(const State* xs, const Control* us, int T) const;  // one thread
//        CCMKIT_HD <law> feedback() const;                                         // level 1
//      (update is device code and is not checked by the concept; a view without it fails to compile
//      in the end-of-step kernel). cuda::GpuFixedFeedback<FB> and cuda::GpuIlqgFeedback<Model> in
//      cuda/gpu_controllers.cuh are the two providers.
//
// NoFeedback<M> is the law that returns 0 (plain MPPI, open-loop rollouts, "none" in the
// comparisons) for any RolloutModel.

#include <concepts>
#include <type_traits>
#include <utility>

#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/systems/feedback.hpp"

namespace ccmkit::rmppi {

/// A tracking feedback law usable inside rollouts of model M: fb(t, x, x_nom, u_nom) returns the
/// correction ADDED to u_nom. t is the time index inside the horizon (0 = the current step). For
/// M = DiscretizedSystem<Sys, I>, every TrackingFeedback<FB, Sys> (ilqg::GainScheduleFeedback,
/// ccm::CcmFeedback, NoFeedback) satisfies it.
template <class FB, class M>
concept RolloutFeedback = RolloutModel<M> &&
    requires(const FB& fb, int t, const typename M::State& x, const typename M::Control& u) {
      { fb(t, x, x, u) } -> std::convertible_to<typename M::Control>;
    };

/// The zero law, for any RolloutModel.
template <RolloutModel M>
struct NoFeedback {
  CCMKIT_HD typename M::Control operator()(int /*t*/, const typename M::State& /*x*/,
                                           const typename M::State& /*x_nom*/,
                                           const typename M::Control& /*u_nom*/) const {
    return M::Control::Zero();
  }
  /// The zero law of the model cast to scalar To (scalar_cast, systems/scalar_cast.hpp).
  template <class To>
    requires requires(const M& m) { m.template cast<To>(); }
  auto cast() const {
    return NoFeedback<decltype(std::declval<const M&>().template cast<To>())>{};
  }
};

/// CPU provider of the tracking feedback used by Tube-MPPI and RMPPI. update() receives the nominal
/// trajectory (T+1 states from x*_0 under U without noise, and the T controls of U) before every
/// sampling pass; feedback() returns the law the rollouts evaluate.
template <class P, class M>
concept FeedbackProvider = RolloutModel<M> &&
    requires(P& p, const P& cp, const typename M::State* xs, const typename M::Control* us, int T) {
      p.update(xs, us, T);
      requires RolloutFeedback<std::decay_t<decltype(cp.feedback())>, M>;
    };

/// A CPU provider for a law that does not depend on the nominal trajectory (none, a fixed gain, CCM).
template <class FB>
struct FixedFeedback {
  FB fb{};
  template <class X, class U>
  void update(const X* /*xs*/, const U* /*us*/, int /*T*/) {}
  const FB& feedback() const { return fb; }
  /// The provider of the law cast to scalar To (the law must have cast<To>()).
  template <class To>
    requires requires(const FB& f) { f.template cast<To>(); }
  auto cast() const {
    return FixedFeedback<decltype(fb.template cast<To>())>{fb.template cast<To>()};
  }
};

/// GPU provider of the tracking feedback (see the header comment for the device-side update()).
template <class P, class M>
concept GpuFeedbackProvider = RolloutModel<M> && requires(P& p, const P& cp, int T) {
  p.allocate(T);
  cp.view();
  requires RolloutFeedback<std::decay_t<decltype(cp.view().feedback())>, M>;
};

}  // namespace ccmkit::rmppi
