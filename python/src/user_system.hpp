#pragma once
// A system defined in Python, for the offline synthesiser and the dense certificate: f(x) and
// optionally A(x) are Python callables (called back under the GIL from whichever thread needs
// them), B is constant. Without A, A(x) is the central finite difference of f.

#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <string>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/certifier.hpp"
#include "ccmkit/offline/system_model.hpp"

namespace ccmkit::python {

struct UserSystem {
  offline::SystemModel model;
  Eigen::VectorXd control_lower, control_upper;
  double fd_step = 1e-6;
  bool analytic_jacobian = false;
};

/// Validates the sizes (B nx x nu with nu < nx and full column rank, boxes lower < upper) and
/// calls f (and A) once at the box centre to check their shapes; throws std::invalid_argument.
UserSystem make_user_system(const std::string& name, int nx, int nu, pybind11::object f, const Eigen::MatrixXd& B,
                            const Eigen::VectorXd& state_lower, const Eigen::VectorXd& state_upper,
                            pybind11::object A, const Eigen::VectorXd& control_lower,
                            const Eigen::VectorXd& control_upper, double fd_step);

/// Throws std::invalid_argument when the system is named like a built-in system but its dimensions,
/// f or B differ from that system's at the built-in fingerprint's probe states (a metric file carries
/// only the name, so such a metric would otherwise drive the built-in controllers).
void check_builtin_name(const UserSystem& system);

/// The fingerprint of the system at the given probe states (default: ccm::fingerprint_points of its box).
ccm::SystemFingerprint fingerprint_of(const UserSystem& system, const std::vector<Eigen::VectorXd>& points);
/// The fingerprint written with a metric synthesised for the system.
ccm::SystemFingerprint fingerprint_of(const UserSystem& system, const ccm::MetricFileData& data);

/// Throws ccm::MetricFileError when the file has a fingerprint and it differs from the system's.
void check_fingerprint(const ccm::MetricFileData& data, const UserSystem& system);

/// Dense certificate of a metric file's data for a Python-defined system: the same margins as
/// offline::verify_metric (C1 on B_perp, the rho-form condition when the file has rho, the bounds
/// on W) with the conditions evaluated on the dynamic-size model. Throws ccm::MetricFileError when
/// the data is invalid or for another system (name, nx, nu).
offline::CertificateResult verify_metric_for(const ccm::MetricFileData& data, const UserSystem& system,
                                             const offline::CertifySettings& settings);

}  // namespace ccmkit::python
