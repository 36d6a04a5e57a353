#pragma once
// The committed CCM metrics as the comparison programs load them, and the CCM feedback they run.
// Header-only; a program that includes it links ccmkit::ccm.

#include <string>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"

namespace ccmkit::notebooks {

/// `override_path` when non-empty, else the committed <source_dir>/offline/metrics/<file_name>.
inline std::string metric_path(const std::string& source_dir, const std::string& override_path, const std::string& file_name) {
  return override_path.empty() ? source_dir + "/offline/metrics/" + file_name : override_path;
}

/// Loads a certified metric file for Sys, in Sys's scalar (double on the CPU, float for the GPU
/// back ends). Throws ccm::MetricFileError (naming the field) for a file that is missing, invalid,
/// for another system or larger than MaxTerms monomials.
template <class Sys, int MaxTerms>
ccm::PolynomialDualMetric<typename Sys::Scalar, Sys::kNX, MaxTerms> load_metric(const std::string& path) {
  return ccm::to_polynomial_metric<typename Sys::Scalar, Sys::kNX, MaxTerms>(
      ccm::load_metric_file(path, ccm::signature_of<Sys>()));
}

/// CCM feedback for controllers that clamp the total control themselves: the min-norm law with
/// the metric's certified lambda, no saturation inside the law (geodesic: degree 3, 8 nodes unless given).
template <class Sys, int MaxTerms>
ccm::CcmFeedback<Sys, MaxTerms> unsaturated_ccm_feedback(
    const ccm::PolynomialDualMetric<typename Sys::Scalar, Sys::kNX, MaxTerms>& metric, const ccm::GeodesicSettings& geodesic = {}) {
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  return ccm::CcmFeedback<Sys, MaxTerms>(Sys{}, metric, geodesic, fs);
}

}  // namespace ccmkit::notebooks
