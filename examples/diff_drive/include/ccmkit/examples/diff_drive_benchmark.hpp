#pragma once
// The differential-drive MPPI benchmark (docs/models.md sec. 4): the problem the MPPI-Generic
// paper (Vlahov et al., arXiv 2409.07563) uses to compare GPU and CPU MPPI libraries.
//
// Problem (the paper's Table 1 and its comparison code, ACDSLab/MPPI_Paper_Example_Code,
// test/include/test/common.hpp):
//  - unicycle / differential drive, x = (px [m], py [m], theta [rad]), u = (v [m/s], omega [rad/s]),
//    forward Euler with dt = 0.02 s, horizon 100 steps (2 s);
//  - control box v in [-0.35, 0.5] m/s, |omega| <= 0.5 rad/s (Table 1's "min/max velocity" and
//    "min/max rotation"; the ROS 2 / Nav2 run of the comparison used exactly these vx/wz limits);
//  - MPPI: lambda = 1, noise std 0.2 on each control channel (Sigma = 0.04 I);
//  - state cost per step q(x) = 5 |p - p_goal| + 5 h(theta - theta_goal) + 20 map(p), summed over
//    t = 1..T (costs.hpp's convention), terminal cost 0 (the comparison code's terminalCost is 0);
//  - an 11 m x 11 m obstacle map at 0.1 m per cell (110 x 110 cells), origin (0, 0), start
//    (1, 1, 0), goal (10, 10, 0), three obstacles near (4.25, 6.25), (6.15, 5.15), (8.2, 8.2).
//
// Where this differs from MPPI-Generic's version, and why:
//  - MPPI-Generic's DiffDrive model takes the two wheel speeds (radius 1 m, track 1 m, each in
//    [-0.35, 0.5], std 0.2), so v = (l + r)/2 and omega = l - r. Nav2's DiffDrive model, the other
//    side of the published comparison, takes (v, omega) with the limits above; so does this one,
//    which makes "std 0.2 per channel" mean the same thing as in Nav2.
//  - Goal distance: MPPI-Generic's ComparisonCost (like Nav2's GoalCritic with power 1) charges
//    weight * Euclidean distance per step (not squared); so does DiffDriveCost.
//  - Heading: MPPI-Generic charges weight * |wrapped angle difference| per step (so does Nav2's
//    GoalAngleCritic with power 1; both only within a distance threshold of the goal, set to 1000 m
//    in the comparison). With both weights 5 that term dominates: over a 2 s horizon at 0.5 m/s,
//    turning by delta off theta_goal towards a goal at bearing beta gains at most about
//    5 v dt T(T+1)/2 (cos(beta - delta) - cos beta) <= 252 delta of distance cost but costs 500 |delta|
//    of heading cost, so that form never turns the robot towards the goal: in closed loop it drives
//    along theta_goal and stalls at (10, 1.1) (seen with beta = 0.99, below). The default here is the smooth, 2 pi periodic
//    h = 1 - cos(theta - theta_goal) (= delta^2 / 2 for small delta), which lets the robot turn by
//    up to about 27 degrees off theta_goal; the |wrapped| form is HeadingCostForm::kAbsWrapped, for
//    like-for-like timing. DiffDriveCost::heading_radius restricts the term to the goal's
//    neighbourhood (Nav2's threshold_to_consider); off (everywhere) in the benchmark. (With the term
//    restricted, the robot takes the diagonal and parks at the edge of the third obstacle's falloff:
//    a local minimum of the 2 s horizon, which turns at most 1 rad.)
//  - Control cost: the published runs had no likelihood-ratio term (MPPI-Generic's Gaussian
//    control_cost_coeff defaults to 0; Nav2's gamma is 0.015). Settings::beta scales ccmkit's exact
//    term lambda/2 u^T Sigma^-1 (u + 2 eps) by (1 - beta); settings() keeps beta = 0 (the exact
//    importance-sampling weight; the timing does not depend on it). In closed loop the exact term
//    (12.5 |u|^2 per step) holds the speed near 0.2 m/s and the robot stalls about 8 m from the
//    goal; with beta = 0.99 (0.01 lambda, the published setting as near as beta < 1 allows) CPU MPPI
//    with 1024 samples reaches the goal from the start in about 3800 steps (tests/rmppi/test_diff_drive.cpp).
//  - Obstacles: MPPI-Generic and Nav2 paint three square blocks of cost 250 (sides 0.5, 0.3
//    and 0.4 m, lower-left corners (4, 6), (6, 5), (8, 8)) and convert the cost to a distance as
//    Nav2's ObstaclesCritic does. Here each block is replaced by its circumscribed circle (centre =
//    block centre, radius = half the diagonal: 0.354, 0.212, 0.283 m) with map value 1 inside (the
//    "core") and a smooth cosine falloff to 0 over 0.3 m outside, and the cost is 20 * map(p), read
//    with bilinear interpolation. The straight line from the start to the goal crosses the third
//    obstacle's core.
//
// Device code: everything the rollouts call (DiffDriveModel::step/control_*, ObstacleCostMap::at,
// DiffDriveCost::running/terminal) is CCMKIT_HD, allocation-free and templated on the scalar, and
// the three structs hold only scalars, ints and a pointer (Eigen's fixed-size matrices are not
// std::is_trivially_copyable), so they are trivially copyable and can be passed to a kernel by
// value. The map view's `cells` must then point to device memory holding the same row-major
// array. The host helpers (make_*_map, DiffDriveBenchmark) allocate and are host-only.

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/model.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit::rmppi {

/// a wrapped to [-pi, pi) (a - 2 pi floor((a + pi) / (2 pi)); up to rounding at the ends).
template <class S>
CCMKIT_HD inline S wrap_angle(S a) {
  using std::floor;
  const S two_pi = S(6.283185307179586476925);
  return a - two_pi * floor((a + S(3.141592653589793238463)) / two_pi);
}

/// Unicycle / differential drive, forward Euler:
///   px+ = px + dt v cos(theta),  py+ = py + dt v sin(theta),  theta+ = theta + dt omega.
/// theta is not wrapped by step() (over one horizon it changes by at most omega_max T dt = 1 rad);
/// the costs are 2 pi periodic in theta. A closed loop that runs long should wrap the measured
/// state (wrap_angle) so that float rollouts keep their accuracy.
template <class S>
struct DiffDriveModel {
  using Scalar = S;
  static constexpr int kNX = 3;
  static constexpr int kNU = 2;
  using State = Vec<S, 3>;    ///< (px [m], py [m], theta [rad])
  using Control = Vec<S, 2>;  ///< (v [m/s], omega [rad/s])

  S dt = S(0.02);          ///< step [s]
  S v_min = S(-0.35);      ///< forward speed box [m/s] (MPPI-Generic Table 1 / Nav2 vx_min, vx_max)
  S v_max = S(0.5);
  S omega_max = S(0.5);    ///< |omega| <= omega_max [rad/s] (Nav2 wz_max)

  CCMKIT_HD static constexpr const char* name() { return "diff_drive"; }

  /// The same model in scalar To (scalar_cast, systems/scalar_cast.hpp; To may be a SIMD batch,
  /// rmppi/simd_lanes.hpp); every field is copied.
  template <class To>
  DiffDriveModel<To> cast() const {
    DiffDriveModel<To> m;
    m.dt = To(dt);
    m.v_min = To(v_min);
    m.v_max = To(v_max);
    m.omega_max = To(omega_max);
    return m;
  }

  CCMKIT_HD State step(const State& x, const Control& u) const {
    const S th = x(2);
    const S ds = dt * u(0);
    S sin_th, cos_th;
    lane_sincos(th, sin_th, cos_th);
    State r;
    r(0) = x(0) + ds * cos_th;
    r(1) = x(1) + ds * sin_th;
    r(2) = th + dt * u(1);
    return r;
  }
  CCMKIT_HD Control control_lower() const {
    Control r;
    r(0) = v_min;
    r(1) = -omega_max;
    return r;
  }
  CCMKIT_HD Control control_upper() const {
    Control r;
    r(0) = v_max;
    r(1) = omega_max;
    return r;
  }
};

/// Non-owning view of an obstacle cost map: nx columns (x) by ny rows (y), row-major,
/// cells[iy * nx + ix] is the value of the cell covering
/// [origin_x + ix res, origin_x + (ix + 1) res) x [origin_y + iy res, origin_y + (iy + 1) res),
/// whose centre is origin + (i + 1/2) res. Values are meant to lie in [0, 1] (1 = obstacle core).
/// S may be a SIMD batch (one query point per lane; systems/lanes.hpp): the cells are then still
/// plain floats (lane_scalar_t<S>) and at() gathers one cell per lane.
template <class S>
struct ObstacleCostMap {
  const lane_scalar_t<S>* cells = nullptr;
  int nx = 0, ny = 0;
  S resolution = S(0.1);  ///< [m / cell]
  S origin_x = S(0), origin_y = S(0);  ///< lower-left corner of cell (0, 0) [m]

  /// The same view in scalar To with the same element type (a SIMD batch of S; the cells are not
  /// copied).
  template <class To>
    requires std::is_same_v<lane_scalar_t<To>, lane_scalar_t<S>>
  ObstacleCostMap<To> cast() const {
    ObstacleCostMap<To> m;
    m.cells = cells;
    m.nx = nx;
    m.ny = ny;
    m.resolution = To(resolution);
    m.origin_x = To(origin_x);
    m.origin_y = To(origin_y);
    return m;
  }

  /// True where (x, y) lies on the map, [origin, origin + n res) in each axis (false for NaN).
  CCMKIT_HD LaneMask<S> contains(S x, S y) const {
    const S gx = (x - origin_x) / resolution, gy = (y - origin_y) / resolution;
    if (cells == nullptr) return LaneMask<S>(false);
    return (gx >= S(0)) & (gx < S(nx)) & (gy >= S(0)) & (gy < S(ny));
  }
  CCMKIT_HD lane_scalar_t<S> cell(int ix, int iy) const { return cells[iy * nx + ix]; }

  /// Bilinear interpolation between the four nearest cell centres (edge cells extended to the
  /// border, like a clamped texture); 1, the maximum cost, outside the map (and for NaN), so that
  /// leaving the map is penalised like an obstacle core. Continuous in (x, y) on the map.
  CCMKIT_HD S at(S x, S y) const {
    using std::floor;
    using I = LaneIndex<S>;
    const LaneMask<S> inside = contains(x, y);
    if (!lane_any<S>(inside)) return S(1);
    const S u = (x - origin_x) / resolution - S(0.5), v = (y - origin_y) / resolution - S(0.5);
    const S fu = floor(u), fv = floor(v);
    const S a = u - fu, b = v - fv;
    // On the map fu is in [-1, nx - 1]: only i0 = -1 and i1 = nx need clamping. The other two
    // clamps only matter for lanes off the map (whose result is replaced by 1 below), which must
    // still read inside the array.
    I i0 = lane_index(fu), j0 = lane_index(fv);
    I i1 = i0 + 1, j1 = j0 + 1;
    const I zero(0), last_x(nx - 1), last_y(ny - 1);
    i0 = where_index<S>(i0 < zero, zero, where_index<S>(i0 > last_x, last_x, i0));
    j0 = where_index<S>(j0 < zero, zero, where_index<S>(j0 > last_y, last_y, j0));
    i1 = where_index<S>(i1 > last_x, last_x, where_index<S>(i1 < zero, zero, i1));
    j1 = where_index<S>(j1 > last_y, last_y, where_index<S>(j1 < zero, zero, j1));
    const I row0 = j0 * nx, row1 = j1 * nx;
    const S c00 = lane_gather<S>(cells, row0 + i0), c10 = lane_gather<S>(cells, row0 + i1);
    const S c01 = lane_gather<S>(cells, row1 + i0), c11 = lane_gather<S>(cells, row1 + i1);
    const S value = (S(1) - b) * ((S(1) - a) * c00 + a * c10) + b * ((S(1) - a) * c01 + a * c11);
    return where(inside, value, S(1));
  }

  /// The value of the cell containing (x, y); 1 outside the map.
  CCMKIT_HD S nearest(S x, S y) const {
    if (!contains(x, y)) return S(1);
    int ix = static_cast<int>((x - origin_x) / resolution), iy = static_cast<int>((y - origin_y) / resolution);
    if (ix > nx - 1) ix = nx - 1;  // rounding at the upper border
    if (iy > ny - 1) iy = ny - 1;
    return cell(ix, iy);
  }
};

/// How DiffDriveCost charges the heading error delta = wrap(theta - theta_goal).
enum class HeadingCostForm : int {
  kOneMinusCos = 0,  ///< h = 1 - cos(delta) in [0, 2]: smooth, periodic (default; see the top of the file)
  kAbsWrapped = 1,   ///< h = |delta| in [0, pi]: MPPI-Generic's ComparisonCost / Nav2's GoalAngleCritic, power 1
};

/// Benchmark state cost, for DiffDriveModel<S>:
///   q(x) = goal_weight |p - p_goal| + heading_weight h(theta - theta_goal) + obstacle_weight map.at(p),
///   running(x, t) = q(x) for t = 1..T, terminal(x) = terminal_weight q(x) (0 in the benchmark).
/// The distance is Euclidean (MPPI-Generic's goal cost with power 1), not squared; the heading term
/// is left out where heading_radius > 0 and |p - p_goal| >= heading_radius.
template <class S>
struct DiffDriveCost {
  using State = Vec<S, 3>;
  ObstacleCostMap<S> map{};
  S goal_x = S(10), goal_y = S(10), goal_theta = S(0);  ///< [m], [m], [rad]
  S goal_weight = S(5);
  S heading_weight = S(5);
  S obstacle_weight = S(20);
  S terminal_weight = S(0);
  HeadingCostForm heading_form = HeadingCostForm::kOneMinusCos;
  /// > 0: the heading term counts only where goal_distance < heading_radius (Nav2's
  /// GoalAngleCritic threshold_to_consider); <= 0: everywhere (the benchmark).
  S heading_radius = S(-1);

  /// The same cost in scalar To with the same element type (a SIMD batch of S, rmppi/simd_lanes.hpp;
  /// the map view is cast, its cells are shared).
  template <class To>
    requires std::is_same_v<lane_scalar_t<To>, lane_scalar_t<S>>
  DiffDriveCost<To> cast() const {
    DiffDriveCost<To> c;
    c.map = map.template cast<To>();
    c.goal_x = To(goal_x);
    c.goal_y = To(goal_y);
    c.goal_theta = To(goal_theta);
    c.goal_weight = To(goal_weight);
    c.heading_weight = To(heading_weight);
    c.obstacle_weight = To(obstacle_weight);
    c.terminal_weight = To(terminal_weight);
    c.heading_form = heading_form;
    c.heading_radius = To(heading_radius);
    return c;
  }

  CCMKIT_HD S goal_distance(const State& x) const {
    using std::sqrt;
    const S dx = x(0) - goal_x, dy = x(1) - goal_y;
    return sqrt(dx * dx + dy * dy);
  }
  /// wrap(theta - theta_goal) in [-pi, pi).
  CCMKIT_HD S heading_error(const State& x) const { return wrap_angle(S(x(2) - goal_theta)); }
  CCMKIT_HD S heading_cost(const State& x) const {
    using std::cos;
    if (heading_form == HeadingCostForm::kAbsWrapped) {
      const S d = heading_error(x);
      return where(d < S(0), S(-d), d);
    }
    return S(1) - cos(x(2) - goal_theta);
  }
  CCMKIT_HD S obstacle_cost(const State& x) const { return map.at(x(0), x(1)); }
  CCMKIT_HD S state_cost(const State& x) const {
    const S d = goal_distance(x);
    const S q = goal_weight * d + obstacle_weight * obstacle_cost(x);
    const LaneMask<S> radius_set = heading_radius > S(0);  // (false for NaN: then everywhere)
    const LaneMask<S> with_heading = (!radius_set) | (d < heading_radius);
    if (!lane_any<S>(with_heading)) return q;
    return where(with_heading, S(q + heading_weight * heading_cost(x)), q);
  }
  CCMKIT_HD S running(const State& x, int /*t*/) const { return state_cost(x); }
  CCMKIT_HD S terminal(const State& x) const { return terminal_weight * state_cost(x); }
};

// ---- Host-side map generation and the benchmark instance --------------------------------------

/// A round obstacle: map value 1 for distance <= radius (the core), then a cosine falloff.
struct CircularObstacle {
  double x = 0, y = 0;   ///< centre [m]
  double radius = 0;     ///< core radius [m]
};

/// Map value of one obstacle at distance d from its centre: 1 for d <= radius,
/// (1 + cos(pi (d - radius) / falloff)) / 2 for radius < d < radius + falloff, 0 beyond
/// (continuously differentiable in d; falloff <= 0 gives a hard disc).
inline double obstacle_profile(double d, double radius, double falloff) {
  if (d <= radius) return 1.0;
  if (!(falloff > 0.0) || d >= radius + falloff) return 0.0;
  return 0.5 * (1.0 + std::cos(3.141592653589793238463 * (d - radius) / falloff));
}

/// The benchmark's geometry (MPPI-Generic's comparison code, its common header): 11 m x 11 m at 0.1 m.
struct DiffDriveMapGeometry {
  int nx = 110, ny = 110;
  double resolution = 0.1;              ///< [m / cell]
  double origin_x = 0.0, origin_y = 0.0;  ///< [m]
  double falloff = 0.3;                 ///< width of the cosine falloff outside each core [m]
};

/// The three benchmark obstacles: circumscribed circles of MPPI-Generic's square blocks
/// (side s at lower-left corner c -> centre c + s/2, radius s / sqrt(2)).
inline std::array<CircularObstacle, 3> diff_drive_benchmark_obstacles() {
  constexpr double kHalfSqrt2 = 0.70710678118654752440;
  return {CircularObstacle{4.0 + 0.25, 6.0 + 0.25, 0.5 * kHalfSqrt2},
          CircularObstacle{6.0 + 0.15, 5.0 + 0.15, 0.3 * kHalfSqrt2},
          CircularObstacle{8.0 + 0.20, 8.0 + 0.20, 0.4 * kHalfSqrt2}};
}

/// Row-major map (ny rows of nx) whose cell value is the largest obstacle_profile() of any
/// obstacle at the cell centre; values in [0, 1]; deterministic. Throws on an empty or
/// non-positive geometry.
template <class S>
std::vector<S> make_obstacle_map(const DiffDriveMapGeometry& g, std::span<const CircularObstacle> obstacles) {
  if (g.nx < 1 || g.ny < 1 || !(g.resolution > 0.0))
    throw std::invalid_argument("make_obstacle_map: need nx, ny >= 1 and resolution > 0, got nx = " + std::to_string(g.nx) +
                                ", ny = " + std::to_string(g.ny) + ", resolution = " + std::to_string(g.resolution));
  std::vector<S> cells(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny), S(0));
  for (int iy = 0; iy < g.ny; ++iy) {
    const double y = g.origin_y + (iy + 0.5) * g.resolution;
    for (int ix = 0; ix < g.nx; ++ix) {
      const double x = g.origin_x + (ix + 0.5) * g.resolution;
      double v = 0.0;
      for (const CircularObstacle& o : obstacles) {
        const double p = obstacle_profile(std::hypot(x - o.x, y - o.y), o.radius, g.falloff);
        if (p > v) v = p;
      }
      cells[static_cast<std::size_t>(iy) * static_cast<std::size_t>(g.nx) + static_cast<std::size_t>(ix)] = static_cast<S>(v);
    }
  }
  return cells;
}

/// The benchmark's 110 x 110 map (DiffDriveMapGeometry{} with diff_drive_benchmark_obstacles()).
template <class S>
std::vector<S> make_benchmark_obstacle_map() {
  const auto obstacles = diff_drive_benchmark_obstacles();
  return make_obstacle_map<S>(DiffDriveMapGeometry{}, obstacles);
}

/// A view of `cells` (which must outlive it) with geometry g.
template <class S>
ObstacleCostMap<S> make_map_view(const std::vector<S>& cells, const DiffDriveMapGeometry& g) {
  if (cells.size() != static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny))
    throw std::invalid_argument("make_map_view: " + std::to_string(cells.size()) + " cells for a " + std::to_string(g.nx) +
                                " x " + std::to_string(g.ny) + " map");
  ObstacleCostMap<S> m;
  m.cells = cells.data();
  m.nx = g.nx;
  m.ny = g.ny;
  m.resolution = static_cast<S>(g.resolution);
  m.origin_x = static_cast<S>(g.origin_x);
  m.origin_y = static_cast<S>(g.origin_y);
  return m;
}

/// Start and goal poses (px, py, theta) of the benchmark.
template <class S>
struct DiffDriveTask {
  Vec<S, 3> start;
  Vec<S, 3> goal;
};

/// start (1, 1, 0), goal (10, 10, 0) (MPPI-Generic's comparison code).
template <class S>
DiffDriveTask<S> diff_drive_benchmark_task() {
  DiffDriveTask<S> t;
  t.start << S(1), S(1), S(0);
  t.goal << S(10), S(10), S(0);
  return t;
}

/// The benchmark instance: owns the map storage and hands out the model, the cost (whose map view
/// points into this object's storage: valid while this object lives; moving the object keeps the
/// storage, a copy has its own), the task and the MPPI settings.
template <class S>
class DiffDriveBenchmark {
 public:
  using Model = DiffDriveModel<S>;
  using Cost = DiffDriveCost<S>;
  using State = Vec<S, 3>;
  using SettingsType = Settings<S, 2>;
  static constexpr int kHorizon = 100;
  static constexpr double kLambda = 1.0;
  static constexpr double kNoiseStd = 0.2;  ///< per control channel: Sigma = 0.04 I

  explicit DiffDriveBenchmark(HeadingCostForm heading_form = HeadingCostForm::kOneMinusCos)
      : cells_(make_benchmark_obstacle_map<S>()), task_(diff_drive_benchmark_task<S>()), heading_form_(heading_form) {}

  Model model() const { return Model{}; }
  ObstacleCostMap<S> map() const { return make_map_view(cells_, geometry_); }
  Cost cost() const {
    Cost c;
    c.map = map();
    c.goal_x = task_.goal(0);
    c.goal_y = task_.goal(1);
    c.goal_theta = task_.goal(2);
    c.heading_form = heading_form_;
    return c;
  }
  State start() const { return task_.start; }
  State goal() const { return task_.goal; }
  const DiffDriveMapGeometry& geometry() const { return geometry_; }
  const std::vector<S>& cells() const { return cells_; }

  /// samples rollouts of horizon 100, lambda 1, Sigma = 0.2^2 I, beta 0, the model's control box.
  SettingsType settings(int samples, int threads = 1, std::uint64_t seed = 0) const {
    SettingsType s;
    s.samples = samples;
    s.horizon = kHorizon;
    s.lambda = static_cast<S>(kLambda);
    s.sigma = static_cast<S>(kNoiseStd * kNoiseStd) * Mat<S, 2, 2>::Identity();
    s.beta = S(0);
    const Model m = model();
    s.control_lower = m.control_lower();
    s.control_upper = m.control_upper();
    s.threads = threads;
    s.seed = seed;
    return s;
  }

 private:
  DiffDriveMapGeometry geometry_{};
  std::vector<S> cells_;
  DiffDriveTask<S> task_;
  HeadingCostForm heading_form_;
};

}  // namespace ccmkit::rmppi
