#pragma once
// State costs for the MPPI samplers.
//
// RolloutCost<C, M> (the concept): for a model M,
//   CCMKIT_HD Scalar running(const State& x, int t) const;  // q(x_t), t = 1..T (index of x_t)
//   CCMKIT_HD Scalar terminal(const State& x) const;        // phi(x_T)
// Conventions (as in the paper's Algorithms 2 and 3): after each step t -> t+1 the sampler adds
// q(x_{t+1}); after the last step it adds phi(x_T). Costs are SUMMED over the horizon, never
// averaged (dividing by T would rescale the temperature lambda and the threshold alpha).
// The quadratic control cost of information-theoretic MPPI is not part of a cost: it comes from
// the likelihood ratio and is added by the sampler (see sampling.hpp for its derivation).

#include <cmath>
#include <concepts>
#include <stdexcept>
#include <string>

#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit::rmppi {

template <class C, class M>
concept RolloutCost = RolloutModel<M> && requires(const C& c, const typename M::State& x, int t) {
  { c.running(x, t) } -> std::convertible_to<typename M::Scalar>;
  { c.terminal(x) } -> std::convertible_to<typename M::Scalar>;
};

/// q(x, t) = 1/2 (x - r_t)^T Q (x - r_t),  phi(x) = 1/2 (x - r_T)^T Qf (x - r_T)   (factor 1/2).
/// r_t = reference[min(t, reference_length - 1)] when `reference` is set (a non-owning pointer,
/// index 0 = the current time; the caller advances it each control step), else x_ref.
template <class S, int NX>
struct QuadraticTrackingCost {
  using State = Vec<S, NX>;
  Mat<S, NX, NX> Q = Mat<S, NX, NX>::Identity();
  Mat<S, NX, NX> Qf = Mat<S, NX, NX>::Zero();
  State x_ref = State::Zero();
  const State* reference = nullptr;
  int reference_length = 0;

  /// The same cost in scalar To (scalar_cast, systems/scalar_cast.hpp). A reference trajectory
  /// cannot be cast (it is a non-owning pointer, on the GPU to device memory): std::invalid_argument.
  template <class To>
  QuadraticTrackingCost<To, NX> cast() const {
    if (reference != nullptr)
      throw std::invalid_argument("QuadraticTrackingCost::cast: a cost with a reference trajectory (reference_length = " +
                                  std::to_string(reference_length) +
                                  ") cannot be cast; cast the reference and set it on the cast cost");
    QuadraticTrackingCost<To, NX> c;
    c.Q = Q.template cast<To>();
    c.Qf = Qf.template cast<To>();
    c.x_ref = x_ref.template cast<To>();
    return c;
  }

  CCMKIT_HD State ref(int t) const {
    if (reference == nullptr || reference_length <= 0) return x_ref;
    return reference[t < reference_length ? t : reference_length - 1];
  }
  CCMKIT_HD S running(const State& x, int t) const {
    const State e = x - ref(t);
    return S(0.5) * e.dot(Q * e);
  }
  CCMKIT_HD S terminal(const State& x) const {
    const State e = x - ref(reference_length > 0 ? reference_length - 1 : 0);
    return S(0.5) * e.dot(Qf * e);
  }
};

/// The double-integrator circle task (the paper's linear experiment, MPPI-Generic's test):
/// x = (px, py, vx, vy); drive counter-clockwise around the circle of radius `radius` at the
/// tangential speed `target_speed`; leaving the annulus |r - radius| <= half_width is a crash.
/// d = |r - radius| is the distance to the centre line, v_tan = v . (-py, px)/r.
///  - Standard cost: q = w_speed (v_tan - v_target)^2 + w_track d^2 + crash_weight 1[d > half_width]
///    (discontinuous: the crash indicator).
///  - Robust cost: q = w_speed (v_tan - v_target)^2 + w_track d
///                   + crash_weight max(0, d - d_soft) / (half_width - d_soft),  d_soft = soft_fraction half_width:
///    a steep, Lipschitz, constraint-like wall that reaches crash_weight at the boundary and keeps
///    rising beyond it (Lemma 3 needs Lipschitz costs).
///  phi(x) = terminal_weight * q(x).
template <class S>
struct CircleCost {
  using State = Vec<S, 4>;
  S radius = S(2);             // [m]
  S half_width = S(0.325);     // annulus [1.675, 2.325] m
  S target_speed = S(2);       // [m/s], counter-clockwise
  S speed_weight = S(1);
  S track_weight = S(10);
  S crash_weight = S(1000);
  S soft_fraction = S(0.7);    // robust cost: the wall starts at 0.7 half_width
  S terminal_weight = S(1);
  bool robust = false;

  /// The same cost in scalar To (scalar_cast, systems/scalar_cast.hpp); every field is copied.
  template <class To>
  CircleCost<To> cast() const {
    CircleCost<To> c;
    c.radius = To(radius);
    c.half_width = To(half_width);
    c.target_speed = To(target_speed);
    c.speed_weight = To(speed_weight);
    c.track_weight = To(track_weight);
    c.crash_weight = To(crash_weight);
    c.soft_fraction = To(soft_fraction);
    c.terminal_weight = To(terminal_weight);
    c.robust = robust;
    return c;
  }

  // Written with where() (systems/lanes.hpp), not branches on S, so that S may be a SIMD batch of
  // samples; for scalars where(c, a, b) is c ? a : b.
  CCMKIT_HD S distance_to_centre_line(const State& x) const {
    using std::sqrt;
    const S r = sqrt(x(0) * x(0) + x(1) * x(1));
    return where(r > radius, S(r - radius), S(radius - r));
  }
  CCMKIT_HD LaneMask<S> crashed(const State& x) const { return !(distance_to_centre_line(x) <= half_width); }
  CCMKIT_HD S tangential_speed(const State& x) const {
    using std::sqrt;
    const S r = sqrt(x(0) * x(0) + x(1) * x(1));
    return where(r > S(1e-9), S((-x(1) * x(2) + x(0) * x(3)) / r), S(0));
  }
  CCMKIT_HD S state_cost(const State& x) const {
    using std::sqrt;
    const S r = sqrt(x(0) * x(0) + x(1) * x(1));
    const S d = where(r > radius, S(r - radius), S(radius - r));
    const S v_tan = where(r > S(1e-9), S((-x(1) * x(2) + x(0) * x(3)) / r), S(0));
    const S dv = v_tan - target_speed;
    S q = speed_weight * dv * dv;
    if (robust) {
      const S d_soft = soft_fraction * half_width;
      q += track_weight * d;
      q = where(d > d_soft, S(q + crash_weight * (d - d_soft) / (half_width - d_soft)), q);
    } else {
      q += track_weight * d * d;
      q = where(!(d <= half_width), S(q + crash_weight), q);
    }
    return q;
  }
  CCMKIT_HD S running(const State& x, int /*t*/) const { return state_cost(x); }
  CCMKIT_HD S terminal(const State& x) const { return terminal_weight * state_cost(x); }

  /// Euclidean Lipschitz bound of the ROBUST running cost on {|v| <= speed_max, r >= r_min}
  /// (Lemma 3's L_q; L_phi = terminal_weight L_q): |grad_p| <= w_track + w_wall
  /// + 2 w_speed |v_tan - v_t| |v| / r (the tangent turns with p), |grad_v| <= 2 w_speed |v_tan - v_t|,
  /// with |v_tan - v_t| <= speed_max + |v_t|. The standard cost is not Lipschitz (crash step).
  S robust_lipschitz_bound(S speed_max, S r_min) const {
    const S dv = speed_max + (target_speed < 0 ? -target_speed : target_speed);
    const S w_wall = crash_weight / (half_width - soft_fraction * half_width);
    return track_weight + w_wall + S(2) * speed_weight * dv * (S(1) + speed_max / r_min);
  }
};

}  // namespace ccmkit::rmppi
