#pragma once
// AutoRally-style running costs on the state layout of autorally_plant.hpp
// x = (px, py, yaw, roll, vx, vy, yaw_rate), u = (steering, throttle).
// Both costs are state costs q(x_t, t) SUMMED over the horizon by the caller (not averaged), with
// t the index of x_t in the horizon (rmppi's RolloutCost concept); there is no terminal cost. They
// do not contain MPPI's control-cost (likelihood-ratio) term, which belongs to the sampler.
// Weights follow docs/models.md sec. 4.
//
// Both also carry a wrong-way term w_wrong max(0, -v_along), v_along the world velocity projected
// on the cost map's driving direction: without it a car that slows down can turn round for free
// (the distance map and the speed term are symmetric in the driving direction). It is ours, not
// the paper's; set wrong_way_weight = 0 to drop it.
// Standard cost (Williams et al.): constant-gradient terms plus a discontinuous crash indicator,
//   c_t = w_track m(px, py) + w_speed (vx - v_target)^2 + w_slip slip^2
//         + w_crash crash_discount^t [m >= track_limit or |roll| > roll_limit or |slip| > slip_limit],
// with m the cost map (0 centre line, 1 boundary) and slip = atan(vy / |vx|).
// Robust cost (Gandhi et al., Sec. VI): the same terms, but each constraint is a continuous hinge
// with high slope instead of an indicator (piece-wise continuous, Lipschitz, as Lemma 3 assumes):
//   c_t = w_track m + w_speed (vx - v_target)^2 + w_slip slip^2
//         + w_crash (max(0, m - track_limit) + max(0, |roll| - roll_limit) + max(0, |slip| - slip_limit)).
// Lane form: S may be a SIMD batch (one sample per lane, the batched CPU executor): the branches on
// values are where() (systems/lanes.hpp; crashed() returns a LaneMask<S>, bool for scalars) and
// cast<To>() gives each cost in scalar To. For scalars the results are those of the plain branches.

#include "ccmkit/racing/cost_map.hpp"
#include "ccmkit/racing/lane_math.hpp"
#include "ccmkit/systems/config.hpp"

namespace ccmkit::racing {

template <class S>
struct AutorallyCostParams {
  S track_weight = S(200);     // w_track, times the map value
  S speed_weight = S(4.25);    // w_speed [1/(m/s)^2]
  S slip_weight = S(10);       // w_slip [1/rad^2]
  S crash_weight = S(10000);   // w_crash (indicator weight, or hinge slope)
  S target_speed = S(7);       // v_target [m/s]
  S track_limit = S(0.65);     // crash when the map reads >= this
  S roll_limit = S(1.57);      // crash when |roll| exceeds this [rad]
  S slip_limit = S(0.5);       // crash when |slip| exceeds this [rad] (0.5 sim, 0.9 real)
  S crash_discount = S(0.95);  // standard cost only: crash term weighted by discount^t (t = step)
  S wrong_way_weight = S(100); // w_wrong [1/(m/s)]

  template <class To>
  AutorallyCostParams<To> cast() const {
    return {To(track_weight), To(speed_weight), To(slip_weight),   To(crash_weight),  To(target_speed),
            To(track_limit),  To(roll_limit),   To(slip_limit),    To(crash_discount), To(wrong_way_weight)};
  }
};

/// max(0, -v_along) [m/s]: speed against the driving direction of the cost map.
template <class S>
CCMKIT_HD inline S autorally_wrong_way_speed(const CostMapView<S>& map, const Vec<S, 7>& x) {
  using std::cos;
  using std::sin;
  S tx, ty;
  map.tangent(x(0), x(1), tx, ty);
  const S c = cos(x(2)), s = sin(x(2));
  const S v_along = (x(4) * c - x(5) * s) * tx + (x(4) * s + x(5) * c) * ty;
  return where<S>(v_along < S(0), S(-v_along), S(0));
}

/// slip = atan(vy / |vx|) with |vx| floored at 0.1 m/s (standstill).
template <class S>
CCMKIT_HD inline S autorally_slip(const Vec<S, 7>& x) {
  const S avx = car_abs(x(4));
  return car_atan(S(x(5) / car_max(avx, S(0.1))));
}

/// The crash test of both costs: map >= track_limit, |roll| > roll_limit or |slip| > slip_limit.
template <class S>
CCMKIT_HD inline LaneMask<S> autorally_crashed(const CostMapView<S>& map, const AutorallyCostParams<S>& p, const Vec<S, 7>& x) {
  const S slip = autorally_slip(x);
  const LaneMask<S> off = map(x(0), x(1)) >= p.track_limit, rolled = car_abs(x(3)) > p.roll_limit,
                    slid = car_abs(slip) > p.slip_limit;
  if constexpr (lane_width<S> == 1) {
    return off || rolled || slid;
  } else {
    return off | rolled | slid;
  }
}

template <class S>
struct AutorallyStandardCost {
  using State = Vec<S, 7>;
  using Control = Vec<S, 2>;
  CostMapView<S> map;
  AutorallyCostParams<S> p;

  CCMKIT_HD LaneMask<S> crashed(const State& x) const { return autorally_crashed(map, p, x); }
  CCMKIT_HD S running(const State& x, int t) const {
    using std::pow;
    const S m = map(x(0), x(1));
    const S slip = autorally_slip(x);
    const S dv = x(4) - p.target_speed;
    const S c = p.track_weight * m + p.speed_weight * dv * dv + p.slip_weight * slip * slip +
                p.wrong_way_weight * autorally_wrong_way_speed(map, x);
    return where<S>(crashed(x), S(c + p.crash_weight * pow(p.crash_discount, S(t))), c);
  }
  CCMKIT_HD S terminal(const State& /*x*/) const { return S(0); }
  template <class To>
  AutorallyStandardCost<To> cast() const {
    return {map.template cast<To>(), p.template cast<To>()};
  }
};

template <class S>
struct AutorallyRobustCost {
  using State = Vec<S, 7>;
  using Control = Vec<S, 2>;
  CostMapView<S> map;
  AutorallyCostParams<S> p;

  CCMKIT_HD static S hinge(S v) { return car_max(v, S(0)); }
  CCMKIT_HD LaneMask<S> crashed(const State& x) const { return autorally_crashed(map, p, x); }
  CCMKIT_HD S running(const State& x, int /*t*/) const {
    const S m = map(x(0), x(1));
    const S slip = autorally_slip(x);
    const S aroll = car_abs(x(3));
    const S aslip = car_abs(slip);
    const S dv = x(4) - p.target_speed;
    return p.track_weight * m + p.speed_weight * dv * dv + p.slip_weight * slip * slip +
           p.wrong_way_weight * autorally_wrong_way_speed(map, x) + p.crash_weight * (hinge(m - p.track_limit) + hinge(aroll - p.roll_limit) + hinge(aslip - p.slip_limit));
  }
  CCMKIT_HD S terminal(const State& /*x*/) const { return S(0); }
  template <class To>
  AutorallyRobustCost<To> cast() const {
    return {map.template cast<To>(), p.template cast<To>()};
  }
};

/// Either cost chosen at run time (one controller instantiation serves both).
template <class S>
struct AutorallyCost {
  using State = Vec<S, 7>;
  CostMapView<S> map;
  AutorallyCostParams<S> p;
  bool robust = true;

  CCMKIT_HD LaneMask<S> crashed(const State& x) const { return autorally_crashed(map, p, x); }
  CCMKIT_HD S running(const State& x, int t) const {
    return robust ? AutorallyRobustCost<S>{map, p}.running(x, t) : AutorallyStandardCost<S>{map, p}.running(x, t);
  }
  CCMKIT_HD S terminal(const State& /*x*/) const { return S(0); }
  template <class To>
  AutorallyCost<To> cast() const {
    return {map.template cast<To>(), p.template cast<To>(), robust};
  }
};

}  // namespace ccmkit::racing
