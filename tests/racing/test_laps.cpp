// Lap timing and distance on scripted trajectories with known answers: driving the centre line at
// constant speed gives laps of exactly L / v and distance L; driving at a constant lateral offset
// d to the left (inside of the counter-clockwise loop) gives distance L - 2 pi d (the offset
// curve's length, since the total curvature is 2 pi) and the same lap time in centre-line terms.
#include <catch2/catch.hpp>

#include <cmath>

#include "ccmkit/racing/laps.hpp"

using namespace ccmkit::racing;
using State = ccmkit::Vec<double, 7>;

namespace {
const Track& track() {
  static const Track t = Track::generate();
  return t;
}
State on_track(const Track& t, double s, double d, double speed) {
  const double h = t.heading(s);
  const Eigen::Vector2d p = t.position(s) + d * Eigen::Vector2d(-std::sin(h), std::cos(h));
  State x = State::Zero();
  x << p.x(), p.y(), h, 0.0, speed, 0.0, 0.0;
  return x;
}
}  // namespace

TEST_CASE("lap timer: centre line at constant speed", "[racing]") {
  const Track& t = track();
  const double v = 7.0, dt = 0.02, s0 = 12.3;
  LapTimer timer(t);
  timer.reset(0.0, on_track(t, s0, 0.0, v));
  const int steps = static_cast<int>(3.5 * t.length() / (v * dt));
  for (int k = 1; k <= steps; ++k) timer.update(k * dt, on_track(t, s0 + v * dt * k, 0.0, v));
  REQUIRE(timer.laps().size() == 3);
  for (const LapRecord& lap : timer.laps()) {
    CHECK(lap.time == Approx(t.length() / v).margin(1e-6));
    CHECK(lap.distance == Approx(t.length()).epsilon(1e-4));
    CHECK(lap.mean_speed == Approx(v));
    CHECK(lap.speed_std == Approx(0).margin(1e-6));
    CHECK(lap.top_speed == Approx(v));
    CHECK(lap.max_slip == Approx(0).margin(1e-12));
    CHECK(lap.crashes == 0);
  }
  CHECK(timer.laps()[1].start_time == Approx(t.length() / v).margin(1e-6));
  CHECK(timer.progress() == Approx(3.5 * t.length()).margin(v * dt));
}

TEST_CASE("lap timer: offset line, varying speed, slip, crash count and teleport", "[racing]") {
  const Track& t = track();
  const double d = 1.0, dt = 0.02;
  LapTimer timer(t);
  timer.reset(0.0, on_track(t, 0.0, d, 5.0));
  // Centre-line progress s(t) = 5 t + 0.5 sin(t) (speed along the centre line 5 + 0.5 cos t).
  auto s_of = [](double time) { return 5.0 * time + 0.5 * std::sin(time); };
  double time = 0;
  int k = 0;
  while (s_of(time) < 2.2 * t.length()) {
    time = ++k * dt;
    State x = on_track(t, s_of(time), d, 5.0 + 0.5 * std::cos(time));
    x(5) = k == 400 ? 3.0 : 0.0;  // one sample with vy = 3 => slip atan(3 / vx)
    timer.update(time, x, k == 500);
  }
  REQUIRE(timer.laps().size() == 2);
  const LapRecord& lap1 = timer.laps()[0];
  const LapRecord& lap2 = timer.laps()[1];
  // Lap 1 ends where s(t) = L: solve by bisection for the truth.
  double lo = 0, hi = 100;
  for (int it = 0; it < 200; ++it) (s_of(0.5 * (lo + hi)) < t.length() ? lo : hi) = 0.5 * (lo + hi);
  CHECK(lap1.time == Approx(lo).margin(2e-3));  // progress is linearly interpolated within a step
  const double offset_length = t.length() - 2 * 3.141592653589793 * d;
  CHECK(lap1.distance == Approx(offset_length).epsilon(2e-3));
  CHECK(lap2.distance == Approx(offset_length).epsilon(2e-3));
  CHECK(lap1.crashes == 1);
  CHECK(lap2.crashes == 0);
  CHECK(timer.total_crashes() == 1);
  CHECK(lap1.max_slip > 0.4);
  CHECK(lap2.max_slip == Approx(0).margin(1e-12));
  CHECK(lap1.top_speed > 5.0);

  // A teleport (crash reset) moves the car without adding distance.
  const double before = timer.progress();
  LapTimer copy = timer;
  copy.update(time + dt, on_track(t, s_of(time) + 3.0, 0.0, 5.0), true, true);
  CHECK(copy.progress() - before == Approx(3.0).margin(0.05));
  CHECK_THROWS_AS(copy.update(time, on_track(t, 0, 0, 5)), std::invalid_argument);
  LapTimer fresh(t);
  CHECK_THROWS_AS(fresh.update(1.0, on_track(t, 0, 0, 5)), std::logic_error);
}
