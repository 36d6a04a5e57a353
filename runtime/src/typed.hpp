#pragma once
// Private helpers of ccmkit::runtime: the metric-capacity dispatch shared by the run-time CCM
// feedback and the controllers, and argument checks with messages that name the argument.

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/runtime/ccm_feedback.hpp"

namespace ccmkit::runtime::detail {

/// Geodesic capacities of the compiled CCM feedback (ccm::CcmFeedback's defaults).
inline constexpr int kCcmMaxDegree = 5;
inline constexpr int kCcmMaxNodes = 12;

/// Monomials a metric needs to hold (W's and rho's).
inline int terms_needed(const ccm::MetricFileData& d) {
  int n = static_cast<int>(d.exponents.size());
  if (d.rho) n = std::max(n, static_cast<int>(d.rho->exponents.size()));
  return n;
}

/// f(std::integral_constant<int, Cap>{}) for a capacity of kCcmCapacities.
template <class F>
auto with_ccm_capacity(int capacity, F&& f) {
  static_assert(kCcmCapacities.size() == 3, "update with_ccm_capacity with kCcmCapacities");
  if (capacity == kCcmCapacities[0]) return f(std::integral_constant<int, kCcmCapacities[0]>{});
  if (capacity == kCcmCapacities[1]) return f(std::integral_constant<int, kCcmCapacities[1]>{});
  if (capacity == kCcmCapacities[2]) return f(std::integral_constant<int, kCcmCapacities[2]>{});
  throw std::logic_error("with_ccm_capacity: " + std::to_string(capacity) + " is not a compiled capacity");
}

/// The fixed-size feedback of system Sys for a metric already checked against Sys.
template <class Sys, int Cap>
ccm::CcmFeedback<Sys, Cap, kCcmMaxDegree, kCcmMaxNodes> make_typed_ccm(const Sys& sys, const ccm::MetricFileData& data,
                                                                       const CcmFeedbackOptions& o) {
  const auto metric = ccm::to_polynomial_metric<double, Sys::kNX, Cap>(data);
  ccm::CcmFeedbackSettings fs;
  fs.law = o.law;
  fs.saturate = o.saturate;
  fs.lambda = o.lambda;
  return ccm::CcmFeedback<Sys, Cap, kCcmMaxDegree, kCcmMaxNodes>(sys, metric, o.geodesic, fs);
}

/// Throws std::invalid_argument unless v has `size` finite entries.
inline void require_vector(const Eigen::VectorXd& v, Eigen::Index size, const std::string& what) {
  if (v.size() != size)
    throw std::invalid_argument(what + " has " + std::to_string(v.size()) + " entries, expected " + std::to_string(size));
  for (Eigen::Index i = 0; i < v.size(); ++i)
    if (!std::isfinite(v(i)))
      throw std::invalid_argument(what + "[" + std::to_string(i) + "] = " + std::to_string(v(i)) + " is not finite");
}

/// Throws std::invalid_argument unless M is rows x cols and finite.
inline void require_matrix(const Eigen::MatrixXd& M, Eigen::Index rows, Eigen::Index cols, const std::string& what) {
  if (M.rows() != rows || M.cols() != cols)
    throw std::invalid_argument(what + " is " + std::to_string(M.rows()) + " x " + std::to_string(M.cols()) +
                                ", expected " + std::to_string(rows) + " x " + std::to_string(cols));
  if (!M.allFinite()) throw std::invalid_argument(what + " has non-finite entries");
}

/// Symmetric with eigenvalues >= 0 (psd) or > 0 (!psd), up to a relative 1e-12.
void require_symmetric(const Eigen::MatrixXd& M, bool positive_definite, const std::string& what);

/// M, or `fallback` when M is empty; then checked as n x n symmetric PSD / PD.
Eigen::MatrixXd weight_or(const Eigen::MatrixXd& M, const Eigen::MatrixXd& fallback, bool positive_definite,
                          const std::string& what);

}  // namespace ccmkit::runtime::detail
