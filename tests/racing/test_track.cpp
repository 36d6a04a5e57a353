// Track geometry and the cost map against the track's own construction: centre-line points read
// 0, points offset by the half width along the normal read 1, offsets in between read d / w.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "ccmkit/racing/cost_map.hpp"
#include "ccmkit/racing/track.hpp"

using namespace ccmkit::racing;

namespace {
const Track& default_track() {
  static const Track t = Track::generate();
  return t;
}
Eigen::Vector2d left_normal(const Track& t, double s) {
  const double h = t.heading(s);
  return {-std::sin(h), std::cos(h)};
}
}  // namespace

TEST_CASE("generated track: closed, about 175 m, varying curvature, total turning 2 pi", "[racing]") {
  const Track& t = default_track();
  CHECK(t.length() == Approx(175.0).margin(0.1));
  CHECK((t.position(0.0) - t.position(t.length())).norm() < 1e-9);
  double kmin = 1e9, kmax = -1e9, turning = 0;
  const int n = 5000;
  for (int k = 0; k < n; ++k) {
    const double s = t.length() * k / n;
    const double kappa = t.curvature(s);
    kmin = std::min(kmin, kappa);
    kmax = std::max(kmax, kappa);
    turning += kappa * t.length() / n;
  }
  INFO("curvature in [" << kmin << ", " << kmax << "], min radius " << t.min_radius());
  CHECK(turning == Approx(2 * 3.141592653589793).epsilon(1e-3));
  CHECK(kmax > 3.0 * std::max(kmin, 1e-3));  // tight corners and near-straights
  CHECK(t.min_radius() > 1.5 * t.half_width());
  // Headings agree with finite differences of positions.
  for (double s : {3.0, 50.0, 120.0}) {
    const Eigen::Vector2d d = t.position(s + 0.05) - t.position(s - 0.05);
    CHECK(std::remainder(std::atan2(d.y(), d.x()) - t.heading(s), 2 * 3.141592653589793) == Approx(0).margin(0.01));
  }
}

TEST_CASE("track projection recovers arc length and signed lateral offset", "[racing]") {
  const Track& t = default_track();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> S(0.0, t.length()), D(-1.9, 1.9);
  for (int k = 0; k < 200; ++k) {
    const double s = S(rng), d = D(rng);
    const Eigen::Vector2d p = t.position(s) + d * left_normal(t, s);
    const Track::Projection pr = t.project(p);
    const Track::Projection near = t.project_near(p, s + 2.0, 6.0);
    CHECK(std::abs(t.delta_s(s, pr.s)) < 0.1);
    CHECK(pr.lateral == Approx(d).margin(0.01));
    CHECK(near.s == Approx(pr.s).margin(1e-9));
  }
}

TEST_CASE("bad track settings throw with the offending value", "[racing]") {
  TrackSettings s;
  s.half_width = -1;
  CHECK_THROWS_WITH(Track::generate(s), Catch::Contains("half_width"));
  s = TrackSettings{};
  s.half_width = 9.0;  // wider than the tightest corner allows
  CHECK_THROWS_WITH(Track::generate(s), Catch::Contains("radius of curvature"));
  s = TrackSettings{};
  s.a2 = 0.9;
  CHECK_THROWS_AS(Track::generate(s), std::invalid_argument);
  std::vector<Eigen::Vector2d> cw;
  for (int k = 0; k < 20; ++k) cw.emplace_back(std::cos(-0.3 * k), std::sin(-0.3 * k));
  CHECK_THROWS_WITH(Track::from_polyline(cw, 0.2, 0.05), Catch::Contains("counter-clockwise"));
  CostMapSettings cs;
  cs.resolution = 0;
  CHECK_THROWS_WITH(CostMap::build(default_track(), cs), Catch::Contains("resolution"));
}

TEST_CASE("cost map reads 0 on the centre line, 1 at the boundary, d/w in between", "[racing]") {
  const Track& t = default_track();
  CostMapSettings cs;
  cs.resolution = 0.1;
  const CostMap map = CostMap::build(t, cs);
  const auto view = map.view<float>();
  // Bilinear interpolation of the 1-Lipschitz function distance / w is exact to within one
  // node spacing times sqrt(2) / w at worst (at the centre line's kink), usually much better.
  const double tol = cs.resolution * std::sqrt(2.0) / t.half_width();
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> S(0.0, t.length()), F(-1.0, 1.0);
  double worst_centre = 0, worst_boundary = 0, worst_inside = 0;
  for (int k = 0; k < 500; ++k) {
    const double s = S(rng);
    const Eigen::Vector2d c = t.position(s), n = left_normal(t, s);
    worst_centre = std::max(worst_centre, std::abs(map(c.x(), c.y())));
    for (double side : {-1.0, 1.0}) {
      const Eigen::Vector2d b = c + side * t.half_width() * n;
      worst_boundary = std::max(worst_boundary, std::abs(map(b.x(), b.y()) - 1.0));
    }
    const double f = F(rng);
    const Eigen::Vector2d q = c + f * t.half_width() * n;
    worst_inside = std::max(worst_inside, std::abs(map(q.x(), q.y()) - std::abs(f)));
    // The float view (what a kernel reads) agrees with the double one.
    CHECK(view(static_cast<float>(q.x()), static_cast<float>(q.y())) == Approx(map(q.x(), q.y())).margin(1e-4));
  }
  INFO("worst centre " << worst_centre << ", boundary " << worst_boundary << ", inside " << worst_inside << ", tol " << tol);
  CHECK(worst_centre <= tol);
  CHECK(worst_boundary <= tol);
  CHECK(worst_inside <= tol);
  // Far outside the track (and outside the grid) the map reads the cap.
  const Eigen::Vector2d lo = t.lower_corner();
  CHECK(map(lo.x() - 100.0, lo.y() - 100.0) == Approx(1.0));
  const Eigen::Vector2d centre_of_bbox = 0.5 * (t.lower_corner() + t.upper_corner());
  CHECK(map(centre_of_bbox.x(), centre_of_bbox.y()) == Approx(1.0));  // infield
}
