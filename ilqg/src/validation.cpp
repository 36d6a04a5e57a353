#include "ccmkit/ilqg/validation.hpp"

namespace ccmkit::ilqg::detail {

std::string describe_matrix(const Eigen::MatrixXd& m) {
  std::ostringstream os;
  const Eigen::IOFormat fmt(6, Eigen::DontAlignCols, ", ", "; ", "", "", "[", "]");
  os << m.format(fmt);
  return os.str();
}

void throw_not_finite(const std::string& what, std::size_t index, const Eigen::MatrixXd& value) {
  std::ostringstream os;
  os << what << " at index " << index << " = " << describe_matrix(value.transpose())
     << " contains NaN or Inf; expected finite values";
  throw std::invalid_argument(os.str());
}

void throw_not_definite(const std::string& what, const Eigen::MatrixXd& value, bool strict, double min_eigenvalue) {
  std::ostringstream os;
  os << what << " = " << describe_matrix(value) << " has smallest eigenvalue " << min_eigenvalue << "; expected a "
     << (strict ? "positive definite" : "positive semidefinite") << " matrix";
  throw std::invalid_argument(os.str());
}

void throw_not_symmetric(const std::string& what, const Eigen::MatrixXd& value) {
  std::ostringstream os;
  os << what << " = " << describe_matrix(value) << " is not symmetric; expected a symmetric matrix";
  throw std::invalid_argument(os.str());
}

}  // namespace ccmkit::ilqg::detail
