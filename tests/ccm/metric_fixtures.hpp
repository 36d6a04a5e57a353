#pragma once
// Metrics shared by the ccm tests.

#include <Eigen/Dense>

#include "ccmkit/ccm/metric.hpp"
#include "ccmkit/ccm/metric_file.hpp"

namespace ccmkit::test {

/// A non-trivial, positive-definite-on-[-2,2]^3 polynomial metric in (x0, x1) of degree 2
/// (6 monomials), with rho(x) = 2 + x0^2. Data form (what a file holds).
inline ccm::MetricFileData quadratic_metric_data() {
  ccm::MetricFileData d;
  d.system_name = "manchester3";
  d.nx = 3;
  d.nu = 1;
  d.depends_on = {0, 1};
  d.exponents = {{0, 0}, {1, 0}, {0, 1}, {2, 0}, {1, 1}, {0, 2}};
  Eigen::Matrix3d W0;
  W0 << 4.0, -1.0, 0.5, -1.0, 3.0, 0.2, 0.5, 0.2, 2.5;
  Eigen::Matrix3d W1;
  W1 << 0.3, 0.1, 0.0, 0.1, -0.2, 0.05, 0.0, 0.05, 0.1;
  Eigen::Matrix3d W2;
  W2 << -0.1, 0.2, 0.1, 0.2, 0.1, 0.0, 0.1, 0.0, -0.05;
  Eigen::Matrix3d W3 = 0.2 * Eigen::Matrix3d::Identity();
  W3(0, 1) = W3(1, 0) = 0.05;
  Eigen::Matrix3d W4;
  W4 << 0.05, -0.02, 0.0, -0.02, 0.04, 0.01, 0.0, 0.01, 0.03;
  Eigen::Matrix3d W5 = 0.1 * Eigen::Matrix3d::Identity();
  d.coefficients = {W0, W1, W2, W3, W4, W5};
  d.rho = ccm::ScalarPolynomialData{{0}, {{0}, {2}}, {2.0, 1.0}};
  d.lambda = 0.5;
  d.eps = 0.01;
  d.w_lower = 0.5;
  d.w_upper = 20.0;
  d.region_lower = Eigen::Vector3d::Constant(-2.0);
  d.region_upper = Eigen::Vector3d::Constant(2.0);
  d.certificate.points_checked = 1000;
  d.certificate.worst_margin = 0.0;
  d.certificate.worst_point = Eigen::Vector3d::Zero();
  d.certificate.condition_number = 40.0;
  d.certificate.date = "2026-12-14T03:00:00Z";
  d.certificate.command = "test fixture";
  d.certificate.checker = "none (test fixture, not certified)";
  return d;
}

/// W(x) = (1 + x0^2) I on R^NX: the non-flat test metric of the issue.
template <class S, int NX, int MaxTerms>
ccm::PolynomialDualMetric<S, NX, MaxTerms> one_plus_x0_squared_metric() {
  ccm::PolynomialDualMetric<S, NX, MaxTerms> m;
  m.basis.n_terms = 2;
  m.basis.n_dep = 1;
  m.basis.dep[0] = 0;
  m.basis.exponent[0][0] = 0;
  m.basis.exponent[1][0] = 2;
  for (int i = 0; i < MaxTerms; ++i) m.coefficient[i].setZero();
  m.coefficient[0] = Mat<S, NX, NX>::Identity();
  m.coefficient[1] = Mat<S, NX, NX>::Identity();
  m.lambda = S(1);
  return m;
}

}  // namespace ccmkit::test
