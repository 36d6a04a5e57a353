#pragma once
// `ccmkit geodesic`: the geodesic between two states for the metric of a metric file, with ccm's
// solvers (ccmkit/ccm/geodesic.hpp, geodesic_backends.hpp). Host only. Energy convention (ccm):
// E = int_0^1 gamma_s^T M(gamma) gamma_s ds, M = W^{-1}; gamma(0) = from (nominal), gamma(1) = to.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ccmkit/ccm/geodesic.hpp"
#include "ccmkit/ccm/geodesic_backends.hpp"
#include "ccmkit/ccm/metric_file.hpp"

namespace ccmkit::offline {

/// Capacities of the geodesic tool (ccm's solver is fixed-size).
inline constexpr int kGeodesicMaxDegree = 8;
inline constexpr int kGeodesicMaxNodes = 17;

struct GeodesicReport {
  double energy = 0.0;
  double straight_line_energy = 0.0;  // E of the straight line (an upper bound on the geodesic energy)
  double validity = 0.0;              // ccm's constant-speed measure, 0 for an exact geodesic
  bool converged = false;
  bool metric_positive_definite = true;
  int iterations = 0;
  std::vector<double> s;                     // sample parameters in [0, 1]
  std::vector<Eigen::VectorXd> gamma, gamma_s;  // curve and its derivative at s
};

/// Throws std::invalid_argument (bad sizes, non-finite states, bad settings, unknown back end).
GeodesicReport compute_geodesic(const ccm::MetricFileData& data, const Eigen::VectorXd& from, const Eigen::VectorXd& to,
                                const ccm::GeodesicSettings& settings, ccm::GeodesicBackend backend, int samples);

/// "builtin", "nlopt" or "ceres"; throws std::invalid_argument otherwise.
ccm::GeodesicBackend parse_geodesic_backend(const std::string& name);

nlohmann::json geodesic_report_json(const GeodesicReport& r, const ccm::MetricFileData& data, const Eigen::VectorXd& from,
                                    const Eigen::VectorXd& to, const ccm::GeodesicSettings& settings,
                                    ccm::GeodesicBackend backend);

}  // namespace ccmkit::offline
