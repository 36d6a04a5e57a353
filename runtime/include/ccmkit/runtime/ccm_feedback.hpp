#pragma once
// CCM tracking feedback whose metric capacity follows the loaded metric: the fixed-size
// ccm::CcmFeedback<Sys, MaxTerms> is compiled for each built-in system at the capacities in
// kCcmCapacities, and the smallest capacity that holds the metric's monomials (and rho's) is
// chosen at construction. A metric with more monomials than the largest capacity is rejected with
// an error naming that limit. Conventions are ccm's (ccmkit/ccm/ccm_feedback.hpp): u = u_nom + k,
// geodesic from x_nom (s = 0) to x (s = 1), energy without a factor 1/2.

#include <Eigen/Core>
#include <array>
#include <memory>
#include <string>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/geodesic.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/runtime/system.hpp"

namespace ccmkit::runtime {

/// Monomial capacities compiled for every built-in system (ascending). A constant metric has 1
/// monomial, degree 4 in 2 states 15, degree 6 in 3 states 84.
inline constexpr std::array<int, 3> kCcmCapacities = {4, 16, 84};
/// The one capacity of the GPU controllers' CCM feedback (every built-in system's default metric
/// fits; the law travels to the kernels by value, and one capacity keeps the CUDA build short). A
/// larger metric is refused on the GPU with a message naming this limit; the CPU takes up to 84.
inline constexpr int kGpuCcmCapacity = 16;

/// The smallest compiled capacity holding `terms` monomials; throws std::invalid_argument naming
/// the largest capacity when none does.
int ccm_capacity_for(int terms);

/// "min_norm" or "integral"; throws std::invalid_argument otherwise.
ccm::CcmLaw parse_ccm_law(const std::string& name);
const char* to_string(ccm::CcmLaw law);

struct CcmFeedbackOptions {
  ccm::CcmLaw law = ccm::CcmLaw::MinNorm;
  bool saturate = true;   // clamp u_nom + k to the system's actuator box
  double lambda = 0;      // rate of the min-norm law [1/s]; <= 0: the metric's certified lambda
  ccm::GeodesicSettings geodesic{};  // degree <= 5, nodes <= 12 (the compiled solver's capacity)
};

/// One evaluation of the law (ccm::CcmFeedbackResult with dynamic sizes).
struct CcmFeedbackReport {
  Eigen::VectorXd k, k_unsaturated;
  double energy = 0;                  // Riemannian energy of the geodesic (distance^2)
  double rate_without_feedback = 0;   // a in dE/dt + 2 lambda E = a + b^T k
  Eigen::VectorXd rate_gradient;      // b
  double energy_rate = 0;             // a + b^T k_unsaturated (<= 0: the rate is achieved)
  double validity = 0;
  int geodesic_iterations = 0;
  bool geodesic_converged = false;
  bool saturated = false;
  bool out_of_region = false;
  bool valid = false;
};

class CcmFeedback {
 public:
  /// Throws ccm::MetricFileError when the metric is invalid or for another system (name, nx, nu),
  /// std::invalid_argument when it exceeds every capacity or the options are invalid.
  CcmFeedback(const System& system, const ccm::MetricFileData& metric, const CcmFeedbackOptions& options = {});
  ~CcmFeedback();
  CcmFeedback(CcmFeedback&&) noexcept;
  CcmFeedback& operator=(CcmFeedback&&) noexcept;

  /// The law at (x, x_nom, u_nom); throws std::invalid_argument for wrong sizes or non-finite values.
  CcmFeedbackReport compute(const Eigen::VectorXd& x, const Eigen::VectorXd& x_nom, const Eigen::VectorXd& u_nom) const;
  /// Riemannian energy of the geodesic from x_nom to x (the squared Riemannian distance).
  double geodesic_energy(const Eigen::VectorXd& x_nom, const Eigen::VectorXd& x) const;

  int capacity() const;  ///< the compiled MaxTerms chosen for this metric
  double lambda() const;  ///< the rate the law uses
  const ccm::MetricFileData& metric() const;
  const CcmFeedbackOptions& options() const;
  const std::string& system_name() const;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

/// Checks the options (geodesic degree 1..5, nodes degree+1..12, ...); throws std::invalid_argument.
void validate_ccm_options(const CcmFeedbackOptions& options);

}  // namespace ccmkit::runtime
