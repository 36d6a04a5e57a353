// AutoRally standard and robust costs: zero on the centre line at the target speed, each term
// against its formula, the standard cost's crash indicator (discounted) and the robust cost's
// continuity with hinge slope w_crash at the limits.
#include <catch2/catch.hpp>

#include <cmath>

#include "ccmkit/racing/costs.hpp"
#include "ccmkit/racing/disturbances.hpp"

using namespace ccmkit::racing;
using State = ccmkit::Vec<double, 7>;

namespace {
const Track& track() {
  static const Track t = Track::generate();
  return t;
}
const CostMap& cmap() {
  static const CostMap m = CostMap::build(track());
  return m;
}
State at_offset(double s, double d, double vx, double vy) {
  const Track& t = track();
  const double h = t.heading(s);
  const Eigen::Vector2d p = t.position(s) + d * Eigen::Vector2d(-std::sin(h), std::cos(h));
  State x = State::Zero();
  x << p.x(), p.y(), h, 0.0, vx, vy, 0.0;
  return x;
}
}  // namespace

TEST_CASE("standard cost: terms, crash indicator and discount", "[racing]") {
  AutorallyStandardCost<double> c{cmap().view<double>(), {}};
  CHECK(c.running(at_offset(30.0, 0.0, 7.0, 0.0), 0) == Approx(0).margin(200 * 0.08));
  // Speed and slip terms on the centre line.
  const State x = at_offset(30.0, 0.0, 5.0, 1.0);
  const double m = cmap()(x(0), x(1));
  const double slip = std::atan(1.0 / 5.0);
  CHECK(c.running(x, 3) == Approx(200 * m + 4.25 * 4.0 + 10 * slip * slip));
  // Off the track beyond the 0.65 threshold: crash, discounted by 0.95^t.
  const State off = at_offset(30.0, 1.6, 7.0, 0.0);
  REQUIRE(cmap()(off(0), off(1)) > 0.65);
  CHECK(c.crashed(off));
  const double base = 200 * cmap()(off(0), off(1));
  CHECK(c.running(off, 0) == Approx(base + 10000));
  CHECK(c.running(off, 10) == Approx(base + 10000 * std::pow(0.95, 10)));
  // Roll and slip limits.
  State rolled = at_offset(30.0, 0.0, 7.0, 0.0);
  rolled(3) = 1.6;
  CHECK(c.crashed(rolled));
  CHECK_FALSE(c.crashed(at_offset(30.0, 0.0, 7.0, 0.0)));
  CHECK(c.crashed(at_offset(30.0, 0.0, 4.0, 4.0 * std::tan(0.55))));
  CHECK(c.terminal(off) == 0.0);
}

TEST_CASE("robust cost: continuous at the limits with hinge slope w_crash", "[racing]") {
  AutorallyRobustCost<double> c{cmap().view<double>(), {}};
  // Slip hinge: cost is continuous at the 0.5 rad limit and its slope beyond is w_crash + 2 w_slip slip.
  auto with_slip = [](double slip) { return at_offset(60.0, 0.0, 6.0, 6.0 * std::tan(slip)); };
  const double eps = 1e-6;
  const double below = c.running(with_slip(0.5 - eps), 0), above = c.running(with_slip(0.5 + eps), 0);
  CHECK(std::abs(above - below) < 1e-1);
  const double slope = (c.running(with_slip(0.6), 0) - c.running(with_slip(0.55), 0)) / 0.05;
  CHECK(slope == Approx(10000 + 10 * (0.6 + 0.55)).epsilon(1e-3));
  // Track hinge: on the centre line the crash term is absent; at map value m > 0.65 it adds
  // w_crash (m - 0.65).
  const State off = at_offset(60.0, 1.7, 7.0, 0.0);
  const double m = cmap()(off(0), off(1));
  REQUIRE(m > 0.65);
  CHECK(c.running(off, 0) == Approx(200 * m + 10000 * (m - 0.65)));
  CHECK(c.running(off, 0) == c.running(off, 50));  // no time dependence
}

TEST_CASE("disturbances are reproducible from the seed and act where and when drawn", "[racing]") {
  DisturbanceSettings s;
  s.seed = 42;
  const Disturbances a = Disturbances::generate(track(), s, 300.0);
  const Disturbances b = Disturbances::generate(track(), s, 300.0);
  s.seed = 43;
  const Disturbances other = Disturbances::generate(track(), s, 300.0);
  REQUIRE(a.patches().size() == 4);
  REQUIRE(a.pushes().size() == b.pushes().size());
  CHECK(a.pushes().size() > 10);  // Poisson rate 0.1 / s over 300 s: about 29
  CHECK(a.pushes().size() < 60);
  CHECK((a.patches()[0].centre - b.patches()[0].centre).norm() == 0.0);
  CHECK((a.patches()[0].centre - other.patches()[0].centre).norm() > 0.0);
  const FrictionPatch& p = a.patches()[1];
  CHECK(a.at(-1.0, p.centre).friction_scale <= p.friction_scale);
  CHECK(a.at(-1.0, p.centre + Eigen::Vector2d(1e3, 0)).friction_scale == 1.0);
  const LateralPush& push = a.pushes()[2];
  CHECK(a.at(push.t_start + 0.5 * push.duration, Eigen::Vector2d(1e3, 1e3)).lateral_accel == push.accel);
  CHECK(std::abs(push.accel) >= s.push_accel_min);
  CHECK(std::abs(push.accel) <= s.push_accel_max);
  s.friction_min = 0.9;
  s.friction_max = 0.5;
  CHECK_THROWS_WITH(Disturbances::generate(track(), s, 10.0), Catch::Contains("friction_min"));
}

TEST_CASE("cost map tangent gives the driving direction; driving the wrong way is penalised", "[racing]") {
  const Track& t = track();
  const auto view = cmap().view<double>();
  for (double s : {5.0, 47.0, 101.0, 170.0}) {
    const State x = at_offset(s, 0.7, 6.0, 0.0);
    double tx, ty;
    view.tangent(x(0), x(1), tx, ty);
    const double h = t.heading(s);
    CHECK(tx * std::cos(h) + ty * std::sin(h) > 0.98);
    CHECK(autorally_wrong_way_speed(view, x) == Approx(0).margin(1e-12));
    State back = x;
    back(2) += 3.141592653589793;  // turned round, driving at 6 m/s against the direction
    CHECK(autorally_wrong_way_speed(view, back) == Approx(6.0).epsilon(0.03));
    AutorallyRobustCost<double> robust{view, {}};
    AutorallyStandardCost<double> standard{view, {}};
    CHECK(robust.running(back, 0) - robust.running(x, 0) == Approx(100 * autorally_wrong_way_speed(view, back)).epsilon(1e-9));
    CHECK(standard.running(back, 0) - standard.running(x, 0) == Approx(100 * autorally_wrong_way_speed(view, back)).epsilon(1e-9));
  }
}
