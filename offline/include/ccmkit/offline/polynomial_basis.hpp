#pragma once
// Monomial basis used to parameterise a dual metric W(x) = sum_i W_i m_i(x).
//
// Convention: the basis lives in *scaled* coordinates z_v = x_{vars[v]} / scale[v], so that on a
// box |x_{vars[v]}| <= scale[v] every monomial is bounded by 1 (this keeps the NLP well scaled).
// m_i(x) = prod_v z_v^{exponents[i][v]}; all exponent vectors with total degree <= degree are
// used, ordered by total degree and then lexicographically (the constant monomial comes first).
// Raw-coordinate coefficients follow from W_i / prod_v scale[v]^{exponents[i][v]}.

#include <Eigen/Core>
#include <vector>

namespace ccmkit::offline {

class MonomialBasis {
 public:
  MonomialBasis() = default;
  /// vars: state indices the polynomial depends on (distinct, < nx); scale: one positive factor
  /// per variable (empty = all 1). Throws std::invalid_argument on bad input.
  MonomialBasis(int nx, std::vector<int> vars, int degree, std::vector<double> scale = {});

  int nx() const { return nx_; }
  int degree() const { return degree_; }
  int size() const { return static_cast<int>(exponents_.size()); }
  const std::vector<int>& vars() const { return vars_; }
  const std::vector<double>& scale() const { return scale_; }
  const std::vector<std::vector<int>>& exponents() const { return exponents_; }

  /// Values m_i(x), i = 0..size()-1.
  void values(const Eigen::VectorXd& x, Eigen::VectorXd& m) const;
  /// Values and the gradient matrix G (size() x nx), G(i, j) = dm_i/dx_j.
  void values_and_gradients(const Eigen::VectorXd& x, Eigen::VectorXd& m, Eigen::MatrixXd& grad) const;
  /// True when state j is one of the basis variables.
  bool depends_on(int j) const;

 private:
  int nx_ = 0;
  int degree_ = 0;
  std::vector<int> vars_;
  std::vector<double> scale_;
  std::vector<std::vector<int>> exponents_;
};

}  // namespace ccmkit::offline
