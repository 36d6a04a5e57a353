#pragma once
// The published constant dual metrics of the planar double integrator (docs/models.md sec. 1), as
// ready-to-use PolynomialDualMetric objects with their exact bounds. They are the independent
// reference the tests, benchmarks and examples compare against; the project's own synthesised
// metric is offline/metrics/double_integrator.json.
//
// Planar double integrator x = (px, py, vx, vy), u = (ax, ay), f = (vx, vy, 0, 0), B = [0; I].
// A constant dual metric W = [[a I, b I], [b I, c I]] is a CCM with rate lambda [1/s] iff W is
// positive definite (a > 0, a c > b^2) and b + lambda a < 0: the B_perp block of the contraction
// condition is C1 = 2 (b + lambda a) I. W is the 2 x 2 matrix K = [[a, b], [b, c]] Kronecker I_2,
// so its eigenvalues are those of K, each twice: (a + c)/2 -+ sqrt(((a - c)/2)^2 + b^2).

#include <cmath>
#include <stdexcept>
#include <string>

#include "ccmkit/ccm/metric.hpp"

namespace ccmkit::ccm {

/// Coefficients (a, b, c) of W = [[a I, b I], [b I, c I]] and the rate lambda [1/s] they certify.
struct DoubleIntegratorConstantMetric {
  double lambda = 0;
  double a = 0;
  double b = 0;
  double c = 0;
};

/// The three published metrics (docs/models.md sec. 1), by increasing rate.
inline constexpr DoubleIntegratorConstantMetric kPublishedDoubleIntegratorMetrics[] = {
    {0.8, 2.0459, -1.9129, 5.2164},
    {1.5, 3.6390, -7.1124, 24.9434},
    {3.5, 2.2417, -8.2434, 59.1073},
};

/// W = [[a I, b I], [b I, c I]] as a constant PolynomialDualMetric with lambda = p.lambda and the
/// exact bounds w_lower I <= W <= w_upper I (unbounded region: the system is linear). Throws
/// std::invalid_argument, naming the values, when W is not positive definite or b + lambda a >= 0
/// (then W is no CCM with that rate).
template <class S = double>
PolynomialDualMetric<S, 4, 1> double_integrator_constant_metric(const DoubleIntegratorConstantMetric& p) {
  const std::string values = "(a, b, c) = (" + std::to_string(p.a) + ", " + std::to_string(p.b) + ", " +
                             std::to_string(p.c) + ")";
  if (!(p.a > 0) || !(p.a * p.c - p.b * p.b > 0) || !std::isfinite(p.c))
    throw std::invalid_argument("double_integrator_constant_metric: " + values +
                                " is not positive definite; expected a > 0 and a c > b^2");
  if (!(p.lambda > 0) || !(p.b + p.lambda * p.a < 0))
    throw std::invalid_argument("double_integrator_constant_metric: " + values + " with lambda = " +
                                std::to_string(p.lambda) + " is no CCM; expected lambda > 0 and b + lambda a < 0");
  Mat<S, 4, 4> W = Mat<S, 4, 4>::Zero();
  for (int i = 0; i < 2; ++i) {
    W(i, i) = S(p.a);
    W(i + 2, i + 2) = S(p.c);
    W(i, i + 2) = W(i + 2, i) = S(p.b);
  }
  auto m = PolynomialDualMetric<S, 4, 1>::constant(W, S(p.lambda));
  const double mid = 0.5 * (p.a + p.c), half_gap = std::hypot(0.5 * (p.a - p.c), p.b);
  m.w_lower = S(mid - half_gap);
  m.w_upper = S(mid + half_gap);
  return m;
}

/// The published metric with rate lambda (0.8, 1.5 or 3.5, matched to 1e-9); throws
/// std::invalid_argument for any other rate.
template <class S = double>
PolynomialDualMetric<S, 4, 1> published_double_integrator_metric(double lambda) {
  for (const auto& p : kPublishedDoubleIntegratorMetrics)
    if (std::abs(p.lambda - lambda) <= 1e-9) return double_integrator_constant_metric<S>(p);
  throw std::invalid_argument("published_double_integrator_metric: lambda = " + std::to_string(lambda) +
                              ", expected one of the published rates 0.8, 1.5, 3.5");
}

}  // namespace ccmkit::ccm
