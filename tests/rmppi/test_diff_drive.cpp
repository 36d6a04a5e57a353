// The differential-drive MPPI benchmark (examples/diff_drive/include/ccmkit/examples/diff_drive_benchmark.hpp): model step against closed
// forms, the obstacle map, the cost's wrapping, float/double agreement of a rollout, and a closed
// loop in which CPU MPPI with 1024 samples drives the robot from the start to the goal around the
// obstacles.
#include <catch2/catch.hpp>

#include <cmath>
#include <complex>
#include <cstdio>
#include <limits>
#include <type_traits>

#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/examples/diff_drive_benchmark.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

using Model = DiffDriveModel<double>;
using Cost = DiffDriveCost<double>;
using State = Vec<double, 3>;
using Control = Vec<double, 2>;
constexpr double kPi = 3.141592653589793238463;

// What a CUDA back end needs: the concepts, and objects it can pass to a kernel by value.
static_assert(RolloutModel<DiffDriveModel<float>> && RolloutModel<Model>);
static_assert(RolloutCost<DiffDriveCost<float>, DiffDriveModel<float>> && RolloutCost<Cost, Model>);
static_assert(std::is_trivially_copyable_v<DiffDriveModel<float>> && std::is_trivially_copyable_v<Model>);
static_assert(std::is_trivially_copyable_v<ObstacleCostMap<float>> && std::is_trivially_copyable_v<ObstacleCostMap<double>>);
static_assert(std::is_trivially_copyable_v<DiffDriveCost<float>> && std::is_trivially_copyable_v<Cost>);

State pose(double x, double y, double th) {
  State s;
  s << x, y, th;
  return s;
}
Control control(double v, double w) {
  Control u;
  u << v, w;
  return u;
}
State roll(const Model& m, State x, const Control& u, int n) {
  for (int k = 0; k < n; ++k) x = m.step(x, u);
  return x;
}

}  // namespace

TEST_CASE("diff drive: control box and step against closed forms", "[rmppi][diff_drive]") {
  const Model m;
  CHECK(m.dt == 0.02);
  CHECK(m.control_lower() == control(-0.35, -0.5));
  CHECK(m.control_upper() == control(0.5, 0.5));

  SECTION("straight line") {
    const State x0 = pose(1.0, -2.0, 0.7);
    const int n = 250;
    const State x = roll(m, x0, control(0.4, 0.0), n);
    const double s = n * m.dt * 0.4;
    CHECK(x(0) == Approx(1.0 + s * std::cos(0.7)).margin(1e-12));
    CHECK(x(1) == Approx(-2.0 + s * std::sin(0.7)).margin(1e-12));
    CHECK(x(2) == 0.7);
  }
  SECTION("pure rotation") {
    const State x0 = pose(3.0, 4.0, -0.2);
    const int n = 400;  // 4 rad: theta is not wrapped by step()
    const State x = roll(m, x0, control(0.0, 0.5), n);
    CHECK(x(0) == 3.0);
    CHECK(x(1) == 4.0);
    CHECK(x(2) == Approx(-0.2 + n * m.dt * 0.5).margin(1e-12));
  }
  SECTION("constant arc") {
    const double v = 0.5, w = -0.4, th0 = 1.1;
    const State x0 = pose(-1.0, 2.0, th0);
    const int n = 300;  // 6 s, 2.4 rad of turning
    const State x = roll(m, x0, control(v, w), n);
    // Forward Euler exactly: p_n = p_0 + dt v sum_{k<n} e^{i(th0 + k w dt)} (a geometric sum).
    const std::complex<double> q = std::polar(1.0, w * m.dt);
    const std::complex<double> sum = std::polar(1.0, th0) * (1.0 - std::pow(q, n)) / (1.0 - q);
    CHECK(x(0) == Approx(-1.0 + m.dt * v * sum.real()).margin(1e-12));
    CHECK(x(1) == Approx(2.0 + m.dt * v * sum.imag()).margin(1e-12));
    CHECK(x(2) == Approx(th0 + n * m.dt * w).margin(1e-12));
    // The continuous arc (radius v / |w|) to first order in dt: |error| <= v dt (w t) / 2 + O(dt^2).
    const double t = n * m.dt, th = th0 + w * t;
    const double xc = -1.0 + v / w * (std::sin(th) - std::sin(th0));
    const double yc = 2.0 - v / w * (std::cos(th) - std::cos(th0));
    const double err = std::hypot(x(0) - xc, x(1) - yc);
    CHECK(err > 0.0);
    CHECK(err < 0.6 * v * m.dt * std::abs(w) * t + 1e-6);
  }
}

TEST_CASE("diff drive: benchmark obstacle map", "[rmppi][diff_drive]") {
  const DiffDriveBenchmark<double> bench;
  const ObstacleCostMap<double> map = bench.map();
  REQUIRE(map.nx == 110);
  REQUIRE(map.ny == 110);
  CHECK(map.resolution == 0.1);
  REQUIRE(bench.cells().size() == 110u * 110u);
  for (double c : bench.cells()) {
    REQUIRE(c >= 0.0);
    REQUIRE(c <= 1.0);
  }

  SECTION("obstacle centres read 1, free space 0") {
    for (const CircularObstacle& o : diff_drive_benchmark_obstacles()) {
      CHECK(map.at(o.x, o.y) == Approx(1.0).margin(1e-12));
      CHECK(map.nearest(o.x, o.y) == 1.0);
      // Just inside the core (on the diagonal, where the cells' centres are farthest away): 1
      // only up to the bilinear blend with the falloff cells; well inside: exactly 1.
      CHECK(map.at(o.x + 0.5 * o.radius, o.y) == Approx(1.0).margin(1e-12));
      // The falloff decreases with distance and reaches 0 past radius + falloff + one cell.
      double prev = 1.0;
      for (double d = o.radius; d < o.radius + 0.3 + 0.15; d += 0.01) {
        const double c = map.at(o.x + d, o.y);
        CHECK(c <= prev + 1e-12);
        prev = c;
      }
      CHECK(map.at(o.x + o.radius + 0.3 + 0.15, o.y) == 0.0);
      CHECK(map.at(o.x - o.radius - 0.3 - 0.15, o.y) == 0.0);
    }
    const auto task = diff_drive_benchmark_task<double>();
    CHECK(map.at(task.start(0), task.start(1)) == 0.0);
    CHECK(map.at(task.goal(0), task.goal(1)) == 0.0);
    CHECK(map.at(2.0, 8.0) == 0.0);
    CHECK(map.at(5.2, 5.7) == 0.0);  // between the first two obstacles
  }
  SECTION("outside the map reads the maximum cost 1") {
    CHECK(map.at(-0.001, 5.0) == 1.0);
    CHECK(map.at(5.0, -0.001) == 1.0);
    CHECK(map.at(11.0, 5.0) == 1.0);  // the map is [0, 11) x [0, 11)
    CHECK(map.at(5.0, 11.0) == 1.0);
    CHECK(map.at(-20.0, 30.0) == 1.0);
    CHECK(map.at(std::numeric_limits<double>::quiet_NaN(), 5.0) == 1.0);
    CHECK(map.nearest(11.0, 5.0) == 1.0);
    CHECK(map.at(0.0, 0.0) == 0.0);     // inside, at the corner
    CHECK(map.at(10.99, 10.99) == 0.0);
    ObstacleCostMap<double> empty;  // no cells: everything is outside
    CHECK(empty.at(1.0, 1.0) == 1.0);
  }
  SECTION("bilinear interpolation between cell centres") {
    // A 3 x 2 map with distinct values: exact at centres, linear in between, clamped at the borders.
    const std::vector<double> cells = {0.0, 0.2, 0.4,   // row iy = 0
                                       0.6, 0.8, 1.0};  // row iy = 1
    DiffDriveMapGeometry g;
    g.nx = 3;
    g.ny = 2;
    g.resolution = 0.5;
    g.origin_x = -1.0;
    g.origin_y = 2.0;
    const ObstacleCostMap<double> m = make_map_view(cells, g);
    CHECK(m.at(-0.75, 2.25) == Approx(0.0).margin(1e-15));  // centre of (0, 0)
    CHECK(m.at(0.25, 2.75) == Approx(1.0));                  // centre of (2, 1)
    CHECK(m.at(-0.5, 2.25) == Approx(0.1));                  // between (0, 0) and (1, 0)
    CHECK(m.at(-0.25, 2.5) == Approx(0.5));                  // between (1, 0) and (1, 1)
    CHECK(m.at(-0.5, 2.5) == Approx(0.4));                   // middle of four
    CHECK(m.at(-0.99, 2.01) == Approx(0.0).margin(1e-15));  // border: clamped to the corner cell
    CHECK(m.at(0.49, 2.99) == Approx(1.0));
    CHECK(m.nearest(-0.26, 2.74) == 0.8);
    CHECK(m.at(0.5, 2.5) == 1.0);  // outside
    CHECK_THROWS_AS(make_map_view(cells, DiffDriveMapGeometry{}), std::invalid_argument);
  }
  SECTION("the float map agrees with the double map") {
    const DiffDriveBenchmark<float> fb;
    const ObstacleCostMap<float> fm = fb.map();
    for (double x = -0.2; x < 11.3; x += 0.037)
      for (double y = -0.2; y < 11.3; y += 0.041) {
        const double d = map.at(x, y);
        const double f = fm.at(static_cast<float>(x), static_cast<float>(y));
        if (std::abs(x - 11.0) > 1e-4 && std::abs(y - 11.0) > 1e-4) REQUIRE(f == Approx(d).margin(1e-5));
      }
  }
}

TEST_CASE("diff drive: cost terms, wrapping and the benchmark settings", "[rmppi][diff_drive]") {
  const DiffDriveBenchmark<double> bench;
  const Cost c = bench.cost();
  CHECK(c.goal_x == 10.0);
  CHECK(c.goal_y == 10.0);
  CHECK(c.goal_theta == 0.0);
  CHECK(c.goal_weight == 5.0);
  CHECK(c.heading_weight == 5.0);
  CHECK(c.obstacle_weight == 20.0);
  CHECK(c.terminal_weight == 0.0);

  CHECK(c.running(pose(10.0, 10.0, 0.0), 1) == 0.0);
  CHECK(c.terminal(pose(3.0, 3.0, 1.0)) == 0.0);
  CHECK(c.running(pose(7.0, 6.0, 0.0), 5) == Approx(5.0 * 5.0));  // 3-4-5, free space, aligned
  const CircularObstacle o = diff_drive_benchmark_obstacles()[1];
  CHECK(c.running(pose(o.x, o.y, 0.0), 5) == Approx(5.0 * std::hypot(10.0 - o.x, 10.0 - o.y) + 20.0));
  CHECK(c.running(pose(10.0, 10.0, kPi / 2), 5) == Approx(5.0 * 1.0));  // 1 - cos(pi/2) = 1
  CHECK(c.running(pose(10.0, 10.0, kPi), 5) == Approx(5.0 * 2.0));
  CHECK(c.running(pose(-1.0, 10.0, 0.0), 5) == Approx(5.0 * 11.0 + 20.0));  // off the map

  SECTION("heading cost wraps") {
    for (HeadingCostForm form : {HeadingCostForm::kOneMinusCos, HeadingCostForm::kAbsWrapped}) {
      Cost cf = c;
      cf.heading_form = form;
      for (double goal_theta : {0.0, 2.5, -3.0}) {
        cf.goal_theta = goal_theta;
        for (double th = -7.0; th < 7.0; th += 0.173) {
          const State x = pose(4.0, 2.0, th);
          const double q = cf.running(x, 1);
          CHECK(cf.running(pose(4.0, 2.0, th + 2 * kPi), 1) == Approx(q).epsilon(1e-12));
          CHECK(cf.running(pose(4.0, 2.0, th - 2 * kPi), 1) == Approx(q).epsilon(1e-12));
          CHECK(cf.running(pose(4.0, 2.0, th + 6 * kPi), 1) == Approx(q).epsilon(1e-12));
          const double e = cf.heading_error(x);
          CHECK(e >= -kPi);
          CHECK(e < kPi);
          CHECK(std::cos(e) == Approx(std::cos(th - goal_theta)).margin(1e-12));
        }
      }
    }
    Cost ca = c;
    ca.heading_form = HeadingCostForm::kAbsWrapped;
    ca.goal_theta = -kPi + 0.1;
    CHECK(ca.heading_cost(pose(0, 0, kPi - 0.1)) == Approx(0.2));  // the short way round
    CHECK(c.heading_cost(pose(0, 0, 0.2)) == Approx(1.0 - std::cos(0.2)));
    CHECK(wrap_angle(kPi) == Approx(-kPi));
    CHECK(wrap_angle(-kPi) == Approx(-kPi));
    CHECK(wrap_angle(7.0) == Approx(7.0 - 2 * kPi));
  }

  SECTION("settings") {
    const Settings<double, 2> s = bench.settings(2048, 2, 7);
    CHECK(s.samples == 2048);
    CHECK(s.horizon == 100);
    CHECK(s.lambda == 1.0);
    CHECK(s.sigma.isApprox(0.04 * Mat<double, 2, 2>::Identity()));
    CHECK(s.beta == 0.0);
    CHECK(s.threads == 2);
    CHECK(s.seed == 7u);
    CHECK_NOTHROW(validate(s));
    const auto consts = detail::make_constants(bench.model(), s);
    CHECK(consts.lower == control(-0.35, -0.5));
    CHECK(consts.upper == control(0.5, 0.5));
    CHECK(bench.start() == pose(1.0, 1.0, 0.0));
    CHECK(bench.goal() == pose(10.0, 10.0, 0.0));
  }
}

TEST_CASE("diff drive: float and double rollouts agree", "[rmppi][diff_drive]") {
  const DiffDriveBenchmark<double> bd;
  const DiffDriveBenchmark<float> bf;
  const auto cd = detail::make_constants(bd.model(), bd.settings(16));
  const auto cf = detail::make_constants(bf.model(), bf.settings(16));
  // A sequence that heads towards the first obstacle, so the map term is exercised.
  std::vector<Control> Ud(100, control(0.45, 0.3));
  std::vector<Vec<float, 2>> Uf(100, Vec<float, 2>(0.45f, 0.3f));
  const State x0 = pose(3.4, 5.3, 0.3);
  const Vec<float, 3> x0f = x0.cast<float>();
  for (int n = 0; n < 16; ++n) {
    const auto rd = open_loop_rollout(bd.model(), bd.cost(), cd, x0, Ud.data(), 100, n, nullptr);
    const auto rf = open_loop_rollout(bf.model(), bf.cost(), cf, x0f, Uf.data(), 100, n, nullptr);
    REQUIRE(std::isfinite(rd.total));
    CHECK(double(rf.state) == Approx(rd.state).epsilon(1e-4));
    CHECK(double(rf.total) == Approx(rd.total).epsilon(1e-4));
  }
}

// Closed loop on the benchmark: model, map, cost (all three terms, weights 5 / 5 / 20, heading
// 1 - cos everywhere), lambda 1, Sigma = 0.04 I, horizon 100, 1024 samples; the plant is the model.
// The one change from DiffDriveBenchmark::settings(): beta = 0.99, i.e. the likelihood-ratio control
// cost scaled to 0.01 lambda, because the published runs of this benchmark had none (MPPI-Generic's
// control_cost_coeff defaults to 0; Nav2's gamma is 0.015). With beta = 0 the exact term
// lambda/2 u^T Sigma^-1 u = 12.5 |u|^2 per step holds the speed near 0.2 m/s and the heading term
// then wins: the robot stalls near (10.5, 1.8), 8.2 m from the goal (seen on this machine).
// About 3800 MPPI iterations of 1024 x 100 rollouts (20-40 s on 2 cores): hidden from the default
// run ("[.]"), registered with ctest as test_diff_drive_closed_loop (label closed_loop, not unit).
TEST_CASE("diff drive: CPU MPPI with 1024 samples drives from the start to the goal", "[.][closed_loop][rmppi][diff_drive]") {
  const DiffDriveBenchmark<double> bench;
  const Model model = bench.model();
  Settings<double, 2> s = bench.settings(1024, 2, 2409);
  s.beta = 0.99;
  Mppi<Model, Cost> mppi(model, bench.cost(), s);
  const auto obstacles = diff_drive_benchmark_obstacles();
  const State goal = bench.goal();
  State x = bench.start();
  const double kGoalTolerance = 0.25;  // [m]
  const int kMaxSteps = 4500;          // 90 s; reached after about 3800 steps (76 s) here
  double min_clearance = std::numeric_limits<double>::infinity();  // to the obstacle cores
  int steps = 0;
  for (; steps < kMaxSteps; ++steps) {
    if (std::hypot(x(0) - goal(0), x(1) - goal(1)) < kGoalTolerance) break;
    const auto r = mppi.step(x);
    REQUIRE(r.u_applied.allFinite());
    REQUIRE((r.u_applied.array() >= model.control_lower().array()).all());
    REQUIRE((r.u_applied.array() <= model.control_upper().array()).all());
    x = model.step(x, r.u_applied);
    x(2) = wrap_angle(x(2));
    REQUIRE(x.allFinite());
    for (const CircularObstacle& o : obstacles) min_clearance = std::min(min_clearance, std::hypot(x(0) - o.x, x(1) - o.y) - o.radius);
    REQUIRE(bench.map().contains(x(0), x(1)));
  }
  const double dist = std::hypot(x(0) - goal(0), x(1) - goal(1));
  std::printf("diff drive closed loop: %d steps (%.2f s), final distance %.3f m, heading %.3f rad, min clearance %.3f m\n",
              steps, steps * model.dt, dist, x(2), min_clearance);
  CHECK(dist < kGoalTolerance);
  CHECK(min_clearance > 0.0);
}

// Heading straight at the third obstacle's core at full speed with a sequence that would drive into
// it (1.7 s away): the obstacle term makes MPPI brake or steer, and the core is never entered.
TEST_CASE("diff drive: CPU MPPI keeps out of an obstacle core it is driving at", "[rmppi][diff_drive]") {
  const DiffDriveBenchmark<double> bench;
  const Model model = bench.model();
  const CircularObstacle o = diff_drive_benchmark_obstacles()[2];
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    Mppi<Model, Cost> mppi(model, bench.cost(), bench.settings(1024, 2, seed));
    mppi.set_control_sequence(std::vector<Control>(100, control(0.5, 0.0)));
    State x = pose(o.x - 0.8, o.y - 0.8, kPi / 4);  // 1.13 m from the centre, 0.85 m from the core
    double min_clearance = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 150; ++k) {  // 3 s; without braking or steering the core is reached after 85 steps
      x = model.step(x, mppi.step(x).u_applied);
      min_clearance = std::min(min_clearance, std::hypot(x(0) - o.x, x(1) - o.y) - o.radius);
    }
    std::printf("diff drive obstacle check, seed %d: min clearance %.3f m, final (%.2f, %.2f, %.2f)\n", int(seed),
                min_clearance, x(0), x(1), x(2));
    CHECK(min_clearance > 0.0);
  }
}
