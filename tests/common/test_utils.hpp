#pragma once
// Helpers shared by ccmkit's tests: random points in a box and central finite differences.

#include <Eigen/Dense>
#include <cmath>
#include <random>

namespace ccmkit::test {

/// Uniform sample in the box [lo, hi] (component-wise).
template <class Vec>
Vec uniform_in_box(std::mt19937_64& rng, const Vec& lo, const Vec& hi) {
  std::uniform_real_distribution<double> U(0.0, 1.0);
  Vec x;
  for (int i = 0; i < x.size(); ++i) x(i) = lo(i) + (hi(i) - lo(i)) * U(rng);
  return x;
}

/// Central finite-difference Jacobian of F: R^n -> R^m at x, step h scaled by max(1, |x_j|).
template <class F, class Vec>
auto central_difference(F&& fun, const Vec& x, double h = 1e-6) {
  using Out = decltype(fun(x));
  Out f0 = fun(x);
  Eigen::MatrixXd J(f0.size(), x.size());
  for (int j = 0; j < x.size(); ++j) {
    const double hj = h * std::max(1.0, std::abs(double(x(j))));
    Vec xp = x, xm = x;
    xp(j) += hj;
    xm(j) -= hj;
    J.col(j) = (Eigen::VectorXd(fun(xp).template cast<double>()) - Eigen::VectorXd(fun(xm).template cast<double>())) / (2 * hj);
  }
  return J;
}

/// max |a - b| / max(1, max |b|): a relative error that is well defined where entries vanish.
inline double relative_error(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  const double scale = std::max(1.0, b.cwiseAbs().maxCoeff());
  return (a - b).cwiseAbs().maxCoeff() / scale;
}

}  // namespace ccmkit::test
