#pragma once
// Interval estimates for the comparison programs' campaigns (header-only, host only):
//  - wilson_interval: the Wilson score interval of a binomial proportion (failure rates);
//  - mcnemar_exact_p: the exact (binomial) McNemar test of two controllers run on the same seeds;
//  - paired_failure_comparison: the difference of two failure rates on the same seeds, with the
//    McNemar p-value and a paired bootstrap percentile interval;
//  - bootstrap_mean_interval / paired_bootstrap_mean_difference: percentile bootstrap intervals of a
//    mean and of a mean paired difference;
//  - quantile_of: a linearly interpolated sample quantile;
//  - bootstrap_median_interval: a percentile-bootstrap interval of a median, over the values or over
//    groups of them (a cluster bootstrap: whole groups, e.g. the steps of one seed, are resampled, so
//    that correlation within a group does not shrink the interval). Used by free_energy_bound; it
//    draws with std::uniform_int_distribution, so its intervals are reproducible for a given
//    standard library (the published free_energy_bound numbers were made with libstdc++).
// The bootstraps draw from std::mt19937_64 (whose sequence the C++ standard fixes) with their own
// index mapping (not std::uniform_int_distribution, whose algorithm is implementation-defined), so
// a given seed gives the same interval on every platform and in every process of a campaign.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ccmkit::notebooks {

/// A closed interval [lo, hi].
struct Interval {
  double lo = 0;
  double hi = 0;
};

/// Wilson score interval of the proportion successes / n at the normal quantile z (1.96: 95%).
/// Unlike the normal approximation p +- z sqrt(p (1 - p) / n) it stays inside [0, 1] and is not
/// degenerate at 0 or n successes (0 of 20 gives [0, 0.161]). std::invalid_argument unless
/// 0 <= successes <= n, n >= 1 and z > 0.
inline Interval wilson_interval(long successes, long n, double z = 1.96) {
  if (n < 1) throw std::invalid_argument("wilson_interval: n = " + std::to_string(n) + "; expected >= 1");
  if (successes < 0 || successes > n)
    throw std::invalid_argument("wilson_interval: successes = " + std::to_string(successes) + "; expected in [0, " +
                                std::to_string(n) + "]");
  if (!(z > 0) || !std::isfinite(z)) throw std::invalid_argument("wilson_interval: z = " + std::to_string(z) + "; expected > 0");
  const double nn = double(n), p = double(successes) / nn, z2 = z * z;
  const double denom = 1 + z2 / nn;
  const double center = (p + z2 / (2 * nn)) / denom;
  const double half = z * std::sqrt(p * (1 - p) / nn + z2 / (4 * nn * nn)) / denom;
  // Exact ends at 0 and n successes (the formula gives them up to rounding).
  return {successes == 0 ? 0.0 : std::max(0.0, center - half), successes == n ? 1.0 : std::min(1.0, center + half)};
}

/// Two-sided exact McNemar test: b and c are the discordant pairs (seeds where only the first,
/// respectively only the second, controller failed). Under the null hypothesis (equal failure
/// probabilities) b ~ Binomial(b + c, 1/2); p = min(1, 2 P(X <= min(b, c))). 1 when b + c = 0.
inline double mcnemar_exact_p(long b, long c) {
  if (b < 0 || c < 0)
    throw std::invalid_argument("mcnemar_exact_p: b = " + std::to_string(b) + ", c = " + std::to_string(c) + "; expected >= 0");
  const long n = b + c, k = std::min(b, c);
  if (n == 0) return 1.0;
  // Sum of the binomial(n, 1/2) probabilities 0..k in log space (n may be thousands).
  const double log_half_n = double(n) * std::log(0.5);
  const double lg_n1 = std::lgamma(double(n) + 1);
  double sum = 0;
  for (long i = 0; i <= k; ++i) sum += std::exp(lg_n1 - std::lgamma(double(i) + 1) - std::lgamma(double(n - i) + 1) + log_half_n);
  return std::min(1.0, 2 * sum);
}

namespace detail {
// Index uniform in [0, n) from one 64-bit draw (53-bit fraction times n: bias below 2^-40 for the
// sample sizes here, and the same on every platform).
inline std::size_t draw_index(std::mt19937_64& rng, std::size_t n) {
  const double u = double(rng() >> 11) * (1.0 / 9007199254740992.0);
  return std::min(n - 1, static_cast<std::size_t>(u * double(n)));
}
// Type-7 quantile (linear interpolation between order statistics) of sorted values.
inline double sorted_quantile(const std::vector<double>& v, double q) {
  const double pos = q * double(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (pos - double(i)) * (v[i + 1] - v[i]);
}
inline void check_bootstrap(const char* who, std::size_t n, int resamples, double level) {
  if (n < 1) throw std::invalid_argument(std::string(who) + ": empty sample; expected at least one value");
  if (resamples < 10) throw std::invalid_argument(std::string(who) + ": resamples = " + std::to_string(resamples) + "; expected >= 10");
  if (!(level > 0 && level < 1)) throw std::invalid_argument(std::string(who) + ": level = " + std::to_string(level) + "; expected in (0, 1)");
}
// Percentile interval of the mean of d over `resamples` resamples of its indices.
inline Interval bootstrap_of_mean(const std::vector<double>& d, int resamples, std::uint64_t seed, double level) {
  std::mt19937_64 rng(seed);
  std::vector<double> means(static_cast<std::size_t>(resamples));
  for (auto& m : means) {
    double s = 0;
    for (std::size_t j = 0; j < d.size(); ++j) s += d[draw_index(rng, d.size())];
    m = s / double(d.size());
  }
  std::sort(means.begin(), means.end());
  const double tail = (1 - level) / 2;
  return {sorted_quantile(means, tail), sorted_quantile(means, 1 - tail)};
}
}  // namespace detail

/// Percentile bootstrap interval (at `level`, 0.95 by default) of the mean of `values`, from
/// `resamples` resamples drawn with `seed`: deterministic. std::invalid_argument for an empty sample,
/// resamples < 10, a level outside (0, 1) or a non-finite value.
inline Interval bootstrap_mean_interval(const std::vector<double>& values, int resamples = 2000, std::uint64_t seed = 1,
                                        double level = 0.95) {
  detail::check_bootstrap("bootstrap_mean_interval", values.size(), resamples, level);
  for (double v : values)
    if (!std::isfinite(v)) throw std::invalid_argument("bootstrap_mean_interval: non-finite value " + std::to_string(v));
  return detail::bootstrap_of_mean(values, resamples, seed, level);
}

/// Paired bootstrap interval of mean(a - b), a[i] and b[i] measured on the same seed i (the seeds
/// are resampled, not the two samples separately). Same conditions as bootstrap_mean_interval, and
/// a.size() == b.size().
inline Interval paired_bootstrap_mean_difference(const std::vector<double>& a, const std::vector<double>& b,
                                                 int resamples = 2000, std::uint64_t seed = 1, double level = 0.95) {
  if (a.size() != b.size())
    throw std::invalid_argument("paired_bootstrap_mean_difference: " + std::to_string(a.size()) + " vs " +
                                std::to_string(b.size()) + " values; expected the same seeds for both");
  detail::check_bootstrap("paired_bootstrap_mean_difference", a.size(), resamples, level);
  std::vector<double> d(a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    d[i] = a[i] - b[i];
    if (!std::isfinite(d[i])) throw std::invalid_argument("paired_bootstrap_mean_difference: non-finite difference at index " + std::to_string(i));
  }
  return detail::bootstrap_of_mean(d, resamples, seed, level);
}

/// Two controllers' failures on the same seeds.
struct PairedFailureComparison {
  long seeds = 0;
  long failures_a = 0, failures_b = 0;
  long only_a = 0, only_b = 0;  // discordant seeds: only A failed, only B failed
  double difference = 0;        // failure rate of A minus that of B
  Interval difference_interval;  // paired bootstrap percentile interval (95% by default)
  double p_value = 1;           // exact McNemar, two-sided
};

/// failed_a[i], failed_b[i]: did controller A, B fail on seed i.
inline PairedFailureComparison paired_failure_comparison(const std::vector<bool>& failed_a, const std::vector<bool>& failed_b,
                                                         int resamples = 2000, std::uint64_t seed = 1, double level = 0.95) {
  if (failed_a.size() != failed_b.size())
    throw std::invalid_argument("paired_failure_comparison: " + std::to_string(failed_a.size()) + " vs " +
                                std::to_string(failed_b.size()) + " runs; expected the same seeds for both");
  PairedFailureComparison r;
  r.seeds = static_cast<long>(failed_a.size());
  std::vector<double> a(failed_a.size()), b(failed_b.size());
  for (std::size_t i = 0; i < failed_a.size(); ++i) {
    a[i] = failed_a[i] ? 1 : 0;
    b[i] = failed_b[i] ? 1 : 0;
    r.failures_a += failed_a[i] ? 1 : 0;
    r.failures_b += failed_b[i] ? 1 : 0;
    r.only_a += (failed_a[i] && !failed_b[i]) ? 1 : 0;
    r.only_b += (!failed_a[i] && failed_b[i]) ? 1 : 0;
  }
  r.p_value = mcnemar_exact_p(r.only_a, r.only_b);
  r.difference_interval = paired_bootstrap_mean_difference(a, b, resamples, seed, level);
  r.difference = double(r.failures_a - r.failures_b) / double(r.seeds);
  return r;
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
