#pragma once
// Offline module's representation of a polynomial dual metric W(x) = M(x)^{-1} and, optionally,
// the multiplier rho(x) of the rho-form CCM condition.
//
//   W(x)   = sum_i coefficients[i] * basis.m_i(x)     (coefficients[i] symmetric nx x nx)
//   rho(x) = sum_i rho_coefficients[i] * rho_basis.m_i(x)   (only when has_rho())
//
// d_v W = sum_j (dW/dx_j) v_j is the directional derivative used in the CCM conditions.

#include <Eigen/Core>
#include <vector>

#include "ccmkit/offline/polynomial_basis.hpp"

namespace ccmkit::offline {

struct DualMetric {
  MonomialBasis basis;
  std::vector<Eigen::MatrixXd> coefficients;  // one symmetric nx x nx matrix per monomial
  MonomialBasis rho_basis;                    // used only when rho_coefficients is non-empty
  std::vector<double> rho_coefficients;

  int nx() const { return basis.nx(); }
  bool has_rho() const { return !rho_coefficients.empty(); }

  /// Throws std::invalid_argument when sizes do not match or a coefficient is not symmetric/finite.
  void validate() const;

  Eigen::MatrixXd W(const Eigen::VectorXd& x) const;
  /// W(x) and d_v W at x.
  void W_and_directional_derivative(const Eigen::VectorXd& x, const Eigen::VectorXd& v, Eigen::MatrixXd& W,
                                    Eigen::MatrixXd& dW) const;
  /// dW/dx_j for all j (nx matrices).
  std::vector<Eigen::MatrixXd> W_partials(const Eigen::VectorXd& x) const;
  double rho(const Eigen::VectorXd& x) const;
};

}  // namespace ccmkit::offline
