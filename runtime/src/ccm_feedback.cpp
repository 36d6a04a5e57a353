#include "ccmkit/runtime/ccm_feedback.hpp"

#include <Eigen/Eigenvalues>
#include <stdexcept>

#include "ccmkit/systems/builtin_systems.hpp"
#include "typed.hpp"

namespace ccmkit::runtime {

namespace detail {

void require_symmetric(const Eigen::MatrixXd& M, bool positive_definite, const std::string& what) {
  const double scale = 1.0 + M.cwiseAbs().maxCoeff();
  if ((M - M.transpose()).cwiseAbs().maxCoeff() > 1e-12 * scale) throw std::invalid_argument(what + " is not symmetric");
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(M, Eigen::EigenvaluesOnly);
  const double lo = es.eigenvalues().minCoeff();
  if (positive_definite ? !(lo > 1e-12 * scale) : !(lo >= -1e-12 * scale))
    throw std::invalid_argument(what + " has smallest eigenvalue " + std::to_string(lo) + ", expected " +
                                (positive_definite ? "> 0 (positive definite)" : ">= 0 (positive semidefinite)"));
}

Eigen::MatrixXd weight_or(const Eigen::MatrixXd& M, const Eigen::MatrixXd& fallback, bool positive_definite,
                          const std::string& what) {
  const Eigen::MatrixXd W = M.size() == 0 ? fallback : M;
  require_matrix(W, fallback.rows(), fallback.cols(), what);
  require_symmetric(W, positive_definite, what);
  return W;
}

}  // namespace detail

int ccm_capacity_for(int terms) {
  for (const int c : kCcmCapacities)
    if (terms <= c) return c;
  throw std::invalid_argument("CCM feedback: the metric has " + std::to_string(terms) +
                              " monomials, more than the largest compiled capacity " +
                              std::to_string(kCcmCapacities.back()) + " (ccmkit::runtime::kCcmCapacities)");
}

ccm::CcmLaw parse_ccm_law(const std::string& name) {
  if (name == "min_norm") return ccm::CcmLaw::MinNorm;
  if (name == "integral") return ccm::CcmLaw::Integral;
  throw std::invalid_argument("CCM law '" + name + "', expected min_norm or integral");
}

const char* to_string(ccm::CcmLaw law) { return law == ccm::CcmLaw::Integral ? "integral" : "min_norm"; }

void validate_ccm_options(const CcmFeedbackOptions& o) {
  const auto& g = o.geodesic;
  if (g.degree < 1 || g.degree > detail::kCcmMaxDegree)
    throw std::invalid_argument("CCM feedback: geodesic degree = " + std::to_string(g.degree) + ", expected 1.." +
                                std::to_string(detail::kCcmMaxDegree));
  if (g.nodes < g.degree + 1 || g.nodes > detail::kCcmMaxNodes)
    throw std::invalid_argument("CCM feedback: geodesic nodes = " + std::to_string(g.nodes) + ", expected degree + 1 = " +
                                std::to_string(g.degree + 1) + " .. " + std::to_string(detail::kCcmMaxNodes));
  if (g.max_iterations < 1)
    throw std::invalid_argument("CCM feedback: geodesic max_iterations = " + std::to_string(g.max_iterations) +
                                ", expected >= 1");
  if (!(g.tolerance > 0) || !std::isfinite(g.tolerance))
    throw std::invalid_argument("CCM feedback: geodesic tolerance = " + std::to_string(g.tolerance) +
                                ", expected a finite value > 0");
  if (std::isnan(o.lambda) || std::isinf(o.lambda))
    throw std::invalid_argument("CCM feedback: lambda = " + std::to_string(o.lambda) + ", expected a finite number");
}

struct CcmFeedback::Impl {
  virtual ~Impl() = default;
  virtual CcmFeedbackReport compute(const Eigen::VectorXd& x, const Eigen::VectorXd& x_nom,
                                    const Eigen::VectorXd& u_nom) const = 0;
  virtual double energy(const Eigen::VectorXd& x_nom, const Eigen::VectorXd& x) const = 0;
  virtual double lambda() const = 0;
  ccm::MetricFileData data;
  CcmFeedbackOptions options;
  int capacity = 0;
};

namespace {

template <class Sys, int Cap>
struct TypedCcm final : CcmFeedback::Impl {
  using Law = ccm::CcmFeedback<Sys, Cap, detail::kCcmMaxDegree, detail::kCcmMaxNodes>;
  Law law;
  TypedCcm(const Sys& sys, const ccm::MetricFileData& d, const CcmFeedbackOptions& o)
      : law(detail::make_typed_ccm<Sys, Cap>(sys, d, o)) {}

  CcmFeedbackReport compute(const Eigen::VectorXd& x, const Eigen::VectorXd& x_nom,
                            const Eigen::VectorXd& u_nom) const override {
    detail::require_vector(x, Sys::kNX, "CCM feedback: x");
    detail::require_vector(x_nom, Sys::kNX, "CCM feedback: x_nom");
    detail::require_vector(u_nom, Sys::kNU, "CCM feedback: u_nom");
    const auto r = law.compute(typename Sys::State(x), typename Sys::State(x_nom), typename Sys::Control(u_nom));
    CcmFeedbackReport o;
    o.k = r.k;
    o.k_unsaturated = r.k_unsaturated;
    o.energy = r.energy;
    o.rate_without_feedback = r.rate_without_feedback;
    o.rate_gradient = r.rate_gradient;
    o.energy_rate = r.energy_rate;
    o.validity = r.validity;
    o.geodesic_iterations = r.geodesic_iterations;
    o.geodesic_converged = r.geodesic_converged;
    o.saturated = r.saturated;
    o.out_of_region = r.out_of_region;
    o.valid = r.valid;
    return o;
  }
  double energy(const Eigen::VectorXd& x_nom, const Eigen::VectorXd& x) const override {
    detail::require_vector(x, Sys::kNX, "geodesic_energy: x");
    detail::require_vector(x_nom, Sys::kNX, "geodesic_energy: x_nom");
    typename Law::Geodesic g;
    law.solver().solve(law.metric(), typename Sys::State(x_nom), typename Sys::State(x), nullptr, g);
    if (!g.metric_positive_definite)
      throw std::invalid_argument("geodesic_energy: W is not positive definite on the curve (outside the metric's region?)");
    return g.energy;
  }
  double lambda() const override { return law.lambda(); }
};

}  // namespace

CcmFeedback::CcmFeedback(const System& system, const ccm::MetricFileData& metric, const CcmFeedbackOptions& options) {
  validate_ccm_options(options);
  ccm::validate_metric_data(metric, ccm::SystemSignature{system.name(), system.nx(), system.nu()});
  const int cap = ccm_capacity_for(detail::terms_needed(metric));
  impl_ = visit_builtin_system(system.name(), [&](auto sys) -> std::unique_ptr<Impl> {
    return detail::with_ccm_capacity(cap, [&](auto c) -> std::unique_ptr<Impl> {
      return std::make_unique<TypedCcm<decltype(sys), decltype(c)::value>>(sys, metric, options);
    });
  });
  impl_->data = metric;
  impl_->options = options;
  impl_->capacity = cap;
}

CcmFeedback::~CcmFeedback() = default;
CcmFeedback::CcmFeedback(CcmFeedback&&) noexcept = default;
CcmFeedback& CcmFeedback::operator=(CcmFeedback&&) noexcept = default;

CcmFeedbackReport CcmFeedback::compute(const Eigen::VectorXd& x, const Eigen::VectorXd& x_nom,
                                       const Eigen::VectorXd& u_nom) const {
  return impl_->compute(x, x_nom, u_nom);
}
double CcmFeedback::geodesic_energy(const Eigen::VectorXd& x_nom, const Eigen::VectorXd& x) const {
  return impl_->energy(x_nom, x);
}
int CcmFeedback::capacity() const { return impl_->capacity; }
double CcmFeedback::lambda() const { return impl_->lambda(); }
const ccm::MetricFileData& CcmFeedback::metric() const { return impl_->data; }
const CcmFeedbackOptions& CcmFeedback::options() const { return impl_->options; }
const std::string& CcmFeedback::system_name() const { return impl_->data.system_name; }

}  // namespace ccmkit::runtime
