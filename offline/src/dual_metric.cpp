#include "ccmkit/offline/dual_metric.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace ccmkit::offline {

void DualMetric::validate() const {
  const int n = nx();
  if (n <= 0) throw std::invalid_argument("DualMetric: state dimension " + std::to_string(n) + ", expected > 0");
  if (static_cast<int>(coefficients.size()) != basis.size())
    throw std::invalid_argument("DualMetric: " + std::to_string(coefficients.size()) + " coefficient matrices for " +
                                std::to_string(basis.size()) + " monomials");
  for (std::size_t i = 0; i < coefficients.size(); ++i) {
    const auto& c = coefficients[i];
    if (c.rows() != n || c.cols() != n)
      throw std::invalid_argument("DualMetric: coefficient " + std::to_string(i) + " is " + std::to_string(c.rows()) +
                                  "x" + std::to_string(c.cols()) + ", expected " + std::to_string(n) + "x" +
                                  std::to_string(n));
    if (!c.allFinite()) throw std::invalid_argument("DualMetric: coefficient " + std::to_string(i) + " is not finite");
    if ((c - c.transpose()).cwiseAbs().maxCoeff() > 1e-9 * (1.0 + c.cwiseAbs().maxCoeff()))
      throw std::invalid_argument("DualMetric: coefficient " + std::to_string(i) + " is not symmetric");
  }
  if (has_rho()) {
    if (rho_basis.nx() != n)
      throw std::invalid_argument("DualMetric: rho basis has nx = " + std::to_string(rho_basis.nx()) +
                                  ", expected " + std::to_string(n));
    if (static_cast<int>(rho_coefficients.size()) != rho_basis.size())
      throw std::invalid_argument("DualMetric: " + std::to_string(rho_coefficients.size()) +
                                  " rho coefficients for " + std::to_string(rho_basis.size()) + " monomials");
    for (double r : rho_coefficients)
      if (!std::isfinite(r)) throw std::invalid_argument("DualMetric: rho coefficient is not finite");
  }
}

Eigen::MatrixXd DualMetric::W(const Eigen::VectorXd& x) const {
  Eigen::VectorXd m;
  basis.values(x, m);
  Eigen::MatrixXd w = Eigen::MatrixXd::Zero(nx(), nx());
  for (int i = 0; i < basis.size(); ++i) w += m(i) * coefficients[static_cast<std::size_t>(i)];
  return w;
}

void DualMetric::W_and_directional_derivative(const Eigen::VectorXd& x, const Eigen::VectorXd& v,
                                              Eigen::MatrixXd& w, Eigen::MatrixXd& dw) const {
  Eigen::VectorXd m;
  Eigen::MatrixXd g;
  basis.values_and_gradients(x, m, g);
  const Eigen::VectorXd dm = g * v;  // d_v m_i
  w.setZero(nx(), nx());
  dw.setZero(nx(), nx());
  for (int i = 0; i < basis.size(); ++i) {
    const auto& c = coefficients[static_cast<std::size_t>(i)];
    w += m(i) * c;
    dw += dm(i) * c;
  }
}

std::vector<Eigen::MatrixXd> DualMetric::W_partials(const Eigen::VectorXd& x) const {
  Eigen::VectorXd m;
  Eigen::MatrixXd g;
  basis.values_and_gradients(x, m, g);
  std::vector<Eigen::MatrixXd> out(static_cast<std::size_t>(nx()), Eigen::MatrixXd::Zero(nx(), nx()));
  for (int j = 0; j < nx(); ++j)
    for (int i = 0; i < basis.size(); ++i) out[static_cast<std::size_t>(j)] += g(i, j) * coefficients[static_cast<std::size_t>(i)];
  return out;
}

double DualMetric::rho(const Eigen::VectorXd& x) const {
  if (!has_rho()) return 0.0;
  Eigen::VectorXd m;
  rho_basis.values(x, m);
  double r = 0.0;
  for (int i = 0; i < rho_basis.size(); ++i) r += m(i) * rho_coefficients[static_cast<std::size_t>(i)];
  return r;
}

}  // namespace ccmkit::offline
