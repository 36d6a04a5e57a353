#pragma once
// Bridge between the offline synthesiser and the ccm module's metric file (format v1, owned by
// ccm: ccmkit/ccm/metric_file.hpp). Files are read and written ONLY through ccm's functions; this
// header converts results to ccm::MetricFileData and re-certifies file data with ccm's condition
// evaluation (ccmkit/ccm/ccm_conditions.hpp), so one implementation of C1 decides every certificate.

#include <string>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/certifier.hpp"
#include "ccmkit/offline/synthesis.hpp"

namespace ccmkit::offline {

/// Largest number of monomials `verify_metric` evaluates (ccm's fixed-size evaluator capacity).
inline constexpr int kVerifyMaxTerms = 84;

/// Metric file contents of a synthesis result: raw-coordinate coefficients, the bounds and the
/// region. The certificate block is left empty; fill it with verify_metric (see certify_file_data).
ccm::MetricFileData to_metric_file_data(const SynthesisResult& result, const SystemModel& model);

/// Dense re-certification of any metric file's data with ccm's conditions at the file's own
/// lambda, eps, w_lower, w_upper and region (rho-form condition too when the file has rho).
/// Throws ccm::MetricFileError for invalid data and std::invalid_argument for an unknown system.
CertificateResult verify_metric(const ccm::MetricFileData& data, const CertifySettings& settings);

/// Runs verify_metric and writes its outcome into data.certificate (points, worst margin and point,
/// condition number w_upper / w_lower, UTC date, command, checker "ccmkit-dense-check v1").
/// When only the upper bound fails on this dense set, data.w_upper is first raised to the largest
/// eigenvalue of W found there (times 1 + 1e-4; w_lower likewise down to the smallest, times 1 - 1e-4) and the check repeated.
CertificateResult certify_file_data(ccm::MetricFileData& data, const CertifySettings& settings,
                                    const std::string& command);

/// Current UTC time as ISO 8601 ("2026-12-14T03:00:00Z").
std::string utc_now_iso8601();

}  // namespace ccmkit::offline
