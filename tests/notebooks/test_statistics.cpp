// The programs' interval estimates (notebooks_cpp/common/statistics.hpp) against closed forms.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>
#include <vector>

#include "statistics.hpp"

using namespace ccmkit::notebooks;

TEST_CASE("wilson_interval matches the closed form and its edge cases", "[notebooks][statistics]") {
  // 5 of 10 at z = 1.96: centre 0.5, half-width 1.96 sqrt(0.025 + 0.0096) / 1.38416.
  const auto a = wilson_interval(5, 10);
  CHECK(a.lo == Approx(0.2365896).epsilon(1e-6));
  CHECK(a.hi == Approx(0.7634104).epsilon(1e-6));
  // 0 of 10: lower end 0, upper end z^2 / (n + z^2).
  const auto b = wilson_interval(0, 10);
  CHECK(b.lo == 0.0);
  CHECK(b.hi == Approx(1.96 * 1.96 / (10 + 1.96 * 1.96)).epsilon(1e-12));
  const auto c = wilson_interval(10, 10);
  CHECK(c.hi == 1.0);
  CHECK(c.lo == Approx(10 / (10 + 1.96 * 1.96)).epsilon(1e-12));
  CHECK_THROWS_WITH(wilson_interval(0, 0), Catch::Matchers::Contains("n = 0"));  // no trials: no interval
  CHECK_THROWS_WITH(wilson_interval(11, 10), Catch::Matchers::Contains("successes = 11"));
}

TEST_CASE("quantile_of and bootstrap_median_interval", "[notebooks][statistics]") {
  CHECK(quantile_of({3, 1, 2, 4}, 0.5) == Approx(2.5));
  CHECK(quantile_of({0, 10}, 0.9) == Approx(9.0));
  CHECK(std::isnan(quantile_of({}, 0.5)));
  // Normal sample of 400: the 95% interval of the median contains 0 and has about the asymptotic
  // width 2 * 1.96 * sqrt(pi / 2) / sqrt(n) = 0.246.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0, 1);
  std::vector<double> v(400);
  for (auto& x : v) x = g(rng);
  const auto ci = bootstrap_median_interval(v, 2000, 1);
  CHECK(ci.lo < 0.0);
  CHECK(ci.hi > 0.0);
  CHECK(ci.hi - ci.lo == Approx(0.246).epsilon(0.35));
  const auto again = bootstrap_median_interval(v, 2000, 1);
  CHECK(again.lo == ci.lo);  // deterministic for a seed
  // Groups: resampling 20 whole groups that share a common offset gives a wider interval than
  // resampling their pooled values as if independent.
  std::vector<std::vector<double>> groups(20);
  for (auto& grp : groups) {
    const double offset = g(rng);
    for (int i = 0; i < 20; ++i) grp.push_back(offset + 0.1 * g(rng));
  }
  std::vector<double> pooled;
  for (const auto& grp : groups) pooled.insert(pooled.end(), grp.begin(), grp.end());
  const auto cluster = bootstrap_median_interval(groups, 2000, 2);
  const auto naive = bootstrap_median_interval(pooled, 2000, 2);
  CHECK(cluster.hi - cluster.lo > 2 * (naive.hi - naive.lo));
}
