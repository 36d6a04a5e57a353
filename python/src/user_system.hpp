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

/// Dense certificate of a metric file's data for a Python-defined system: the same margins as
/// offline::verify_metric (C1 on B_perp, the rho-form condition when the file has rho, the bounds
/// on W) with the conditions evaluated on the dynamic-size model. Throws ccm::MetricFileError when
/// the data is invalid or for another system (name, nx, nu).
offline::CertificateResult verify_metric_for(const ccm::MetricFileData& data, const UserSystem& system,
                                             const offline::CertifySettings& settings);

}  // namespace ccmkit::python
