#pragma once
// Input checks shared by the iLQG solver, costs and gain computation. Each throws
// std::invalid_argument with a message naming the value and what was expected.

#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace ccmkit::ilqg {

namespace detail {
std::string describe_matrix(const Eigen::MatrixXd& m);
[[noreturn]] void throw_not_finite(const std::string& what, std::size_t index, const Eigen::MatrixXd& value);
[[noreturn]] void throw_not_definite(const std::string& what, const Eigen::MatrixXd& value, bool strict,
                                     double min_eigenvalue);
[[noreturn]] void throw_not_symmetric(const std::string& what, const Eigen::MatrixXd& value);
}  // namespace detail

/// All entries finite; `index` is the time index reported in the message.
template <class Derived>
void require_finite(const Eigen::MatrixBase<Derived>& v, const std::string& what, std::size_t index) {
  if (!v.allFinite()) detail::throw_not_finite(what, index, v.template cast<double>());
}

template <class Derived>
void require_symmetric(const Eigen::MatrixBase<Derived>& m, const std::string& what) {
  const Eigen::MatrixXd d = m.template cast<double>();
  if (!d.allFinite()) detail::throw_not_finite(what, 0, d);
  const double scale = std::max(1.0, d.cwiseAbs().maxCoeff());
  if ((d - d.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) detail::throw_not_symmetric(what, d);
}

/// Symmetric positive semidefinite (smallest eigenvalue >= -1e-12 relative).
template <class Derived>
void require_symmetric_psd(const Eigen::MatrixBase<Derived>& m, const std::string& what) {
  require_symmetric(m, what);
  const Eigen::MatrixXd d = m.template cast<double>();
  const double lo = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(d, Eigen::EigenvaluesOnly).eigenvalues().minCoeff();
  if (lo < -1e-12 * std::max(1.0, d.cwiseAbs().maxCoeff())) detail::throw_not_definite(what, d, false, lo);
}

/// Symmetric positive definite (Cholesky succeeds).
template <class Derived>
void require_symmetric_pd(const Eigen::MatrixBase<Derived>& m, const std::string& what) {
  require_symmetric(m, what);
  const Eigen::MatrixXd d = m.template cast<double>();
  const double lo = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(d, Eigen::EigenvaluesOnly).eigenvalues().minCoeff();
  if (!(lo > 0.0) || Eigen::LLT<Eigen::MatrixXd>(d).info() != Eigen::Success) detail::throw_not_definite(what, d, true, lo);
}

}  // namespace ccmkit::ilqg
