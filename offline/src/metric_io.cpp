#include "ccmkit/offline/metric_io.hpp"

#include <algorithm>
#include <ctime>
#include <stdexcept>

#include "ccmkit/ccm/ccm_conditions.hpp"
#include "ccmkit/systems/builtin_systems.hpp"

namespace ccmkit::offline {
namespace {

template <AnnihilatedSystem Sys>
CertificateResult verify_for(const Sys& sys, const ccm::MetricFileData& data, const CertifySettings& settings) {
  using State = typename Sys::State;
  const auto metric = ccm::to_polynomial_metric<double, Sys::kNX, kVerifyMaxTerms>(data);
  const double eps = data.eps;
  // C2 (ccm's killing_violation) wherever it does not hold by structure: B depends on the state,
  // or W depends on a state that B acts on.
  bool check_killing = !Sys::kConstantInputMatrix;
  const typename Sys::InputMatrix B = sys.B(State(0.5 * (data.region_lower + data.region_upper)));
  for (int v : data.depends_on)
    if (B.row(v).cwiseAbs().maxCoeff() > 0.0) check_killing = true;
  // margin = -eps - condition_max_eig reproduces ccm's margin min(-eps - c1, -rho_max).
  PointEvaluator ev = [sys, metric, eps, check_killing](const Eigen::VectorXd& x) {
    const State xs = x;
    const ccm::CcmPointCheck c = ccm::check_ccm_at(sys, metric, xs);
    PointConditions pc;
    pc.condition_max_eig = metric.has_rho ? std::max(c.c1_max_eig, c.rho_max_eig - eps) : c.c1_max_eig;
    pc.w_min_eig = c.w_min_eig;
    pc.w_max_eig = c.w_max_eig;
    if (check_killing) pc.killing_max_abs = ccm::killing_violation(sys, metric, xs);
    return pc;
  };
  return certify_region(ev, data.region_lower, data.region_upper, data.eps, data.w_lower, data.w_upper, settings);
}

}  // namespace

ccm::MetricFileData to_metric_file_data(const SynthesisResult& r, const SystemModel& model) {
  ccm::MetricFileData d;
  d.system_name = model.name;
  d.nx = model.nx;
  d.nu = model.nu;
  d.depends_on = r.metric.basis.vars();
  d.exponents = r.metric.basis.exponents();
  d.coefficients = raw_coefficients(r.metric);
  for (auto& c : d.coefficients) c = 0.5 * (c + c.transpose()).eval();
  if (r.metric.has_rho()) {
    ccm::ScalarPolynomialData rho;
    rho.depends_on = r.metric.rho_basis.vars();
    rho.exponents = r.metric.rho_basis.exponents();
    rho.coefficients = raw_rho_coefficients(r.metric);
    d.rho = rho;
  }
  d.lambda = r.lambda;
  d.eps = r.eps;
  d.w_lower = r.w_lower;
  d.w_upper = r.w_upper;
  d.region_lower = r.region_lower;
  d.region_upper = r.region_upper;
  // Placeholder certificate (valid shape) until certify_file_data fills it.
  d.certificate.worst_point = 0.5 * (r.region_lower + r.region_upper);
  d.certificate.condition_number = r.w_upper / r.w_lower;
  d.certificate.checker = "none";
  return d;
}

CertificateResult verify_metric(const ccm::MetricFileData& data, const CertifySettings& settings) {
  ccm::validate_metric_data(data);
  const std::string& n = data.system_name;
  CertifySettings s = settings;
  if (s.grid_dims.empty()) {
    // Grid over the states the conditions depend on (for states they do not depend on, one value is as good as any).
    const SystemModel model = system_model_by_name(n);
    s.grid_dims = relevant_states(model, data.depends_on, data.region_lower, data.region_upper);
    if (s.grid_dims.empty()) s.grid_budget = 1;
  }
  return visit_offline_system(n, [&](auto sys) { return verify_for(sys, data, s); });
}

std::string utc_now_iso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

CertificateResult certify_file_data(ccm::MetricFileData& data, const CertifySettings& settings,
                                    const std::string& command) {
  CertificateResult c = verify_metric(data, settings);
  if (c.worst_upper_margin < 0.0 || c.worst_lower_margin < 0.0) {
    // w_upper and w_lower are the bounds found on the synthesis' own dense set; the file's set may
    // find a larger (smaller) eigenvalue of W. The bound is then moved to it (it is an outcome, not
    // a constraint) and re-checked.
    if (c.worst_upper_margin < 0.0) data.w_upper = c.w_max * (1.0 + 1e-4);
    if (c.worst_lower_margin < 0.0) data.w_lower = c.w_min * (1.0 - 1e-4);
    c = verify_metric(data, settings);
  }
  data.certificate.points_checked = c.points_checked;
  data.certificate.worst_margin = c.worst_margin;
  data.certificate.worst_point = c.worst_point;
  data.certificate.condition_number = data.w_upper / data.w_lower;
  data.certificate.date = utc_now_iso8601();
  data.certificate.command = command;
  data.certificate.checker = "ccmkit-dense-check v1";
  return c;
}

}  // namespace ccmkit::offline
