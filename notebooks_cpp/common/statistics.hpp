#pragma once
// Small interval estimates for the programs' reports (header-only, host code):
//  - wilson_interval: the Wilson score interval of a binomial proportion;
//  - quantile_of: a linearly interpolated sample quantile;
//  - bootstrap_median_interval: a percentile-bootstrap interval of a median, over the values or
//    over groups of them (a cluster bootstrap: whole groups, e.g. the steps of one seed, are
//    resampled, so that correlation within a group does not shrink the interval).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ccmkit::notebooks {

struct Interval {
  double lo = 0, hi = 0;
};

/// Wilson score interval of the proportion successes / n at the normal quantile z (1.96: 95%).
/// n = 0 gives [0, 1]. Throws std::invalid_argument unless 0 <= successes <= n and z > 0.
inline Interval wilson_interval(long long successes, long long n, double z = 1.96) {
  if (n < 0 || successes < 0 || successes > n || !(z > 0))
    throw std::invalid_argument("wilson_interval: successes = " + std::to_string(successes) + ", n = " + std::to_string(n) +
                                ", z = " + std::to_string(z) + "; expected 0 <= successes <= n and z > 0");
  if (n == 0) return {0.0, 1.0};
  const double p = double(successes) / double(n), nn = double(n), z2 = z * z;
  const double centre = (p + z2 / (2 * nn)) / (1 + z2 / nn);
  const double half = z / (1 + z2 / nn) * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn));
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

/// The q-quantile (0 <= q <= 1) of v with linear interpolation between order statistics; NaN for
/// an empty v.
inline double quantile_of(std::vector<double> v, double q) {
  if (!(q >= 0 && q <= 1)) throw std::invalid_argument("quantile_of: q = " + std::to_string(q) + ", expected 0 <= q <= 1");
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(std::floor(pos));
  const double f = pos - double(i);
  return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

/// Percentile-bootstrap interval (level 0.95: the 2.5% and 97.5% quantiles) of the median of the
/// pooled values of `groups`, resampling whole groups with replacement (`resamples` times,
/// std::mt19937_64 seeded with `seed`: deterministic). With a single group the values themselves are
/// resampled. Empty input: {NaN, NaN}.
inline Interval bootstrap_median_interval(const std::vector<std::vector<double>>& groups, int resamples = 2000,
                                          std::uint64_t seed = 0, double level = 0.95) {
  if (resamples < 10 || !(level > 0 && level < 1))
    throw std::invalid_argument("bootstrap_median_interval: resamples = " + std::to_string(resamples) + ", level = " +
                                std::to_string(level) + "; expected resamples >= 10 and 0 < level < 1");
  std::vector<std::vector<double>> g;
  for (const auto& x : groups)
    if (!x.empty()) g.push_back(x);
  if (g.empty()) return {std::nan(""), std::nan("")};
  if (g.size() == 1) {  // resample the values
    std::vector<std::vector<double>> single;
    for (double v : g[0]) single.push_back({v});
    g = std::move(single);
  }
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<std::size_t> pick(0, g.size() - 1);
  std::vector<double> medians, pooled;
  medians.reserve(static_cast<std::size_t>(resamples));
  for (int b = 0; b < resamples; ++b) {
    pooled.clear();
    for (std::size_t k = 0; k < g.size(); ++k) {
      const auto& x = g[pick(rng)];
      pooled.insert(pooled.end(), x.begin(), x.end());
    }
    medians.push_back(quantile_of(pooled, 0.5));
  }
  return {quantile_of(medians, (1 - level) / 2), quantile_of(medians, 1 - (1 - level) / 2)};
}

/// The same for one flat sample (the values resampled).
inline Interval bootstrap_median_interval(const std::vector<double>& values, int resamples = 2000, std::uint64_t seed = 0,
                                          double level = 0.95) {
  return bootstrap_median_interval(std::vector<std::vector<double>>{values}, resamples, seed, level);
}

}  // namespace ccmkit::notebooks
