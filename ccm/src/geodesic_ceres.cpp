// Ceres back end of the geodesic solver (compiled only when Ceres is found): one residual block
// of all node residuals with the analytic Jacobian of geodesic_residuals().

#include <ceres/ceres.h>

#include "ccmkit/ccm/geodesic_backends.hpp"

namespace ccmkit::ccm::detail {
namespace {
class GeodesicCost final : public ceres::CostFunction {
 public:
  GeodesicCost(int n, int m, const std::function<bool(const double*, double*, double*)>& fun) : fun_(fun) {
    set_num_residuals(m);
    mutable_parameter_block_sizes()->push_back(n);
  }
  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    return fun_(parameters[0], residuals, jacobians ? jacobians[0] : nullptr);
  }

 private:
  const std::function<bool(const double*, double*, double*)>& fun_;
};
}  // namespace

ExternalSolveReport ceres_least_squares(int n, int m, const std::function<bool(const double*, double*, double*)>& fun,
                                        double* x, const ExternalBackendSettings& settings) {
  ceres::Problem::Options popt;
  popt.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  problem.AddResidualBlock(new GeodesicCost(n, m, fun), nullptr, x);
  ceres::Solver::Options opt;
  opt.linear_solver_type = ceres::DENSE_QR;
  opt.max_num_iterations = settings.max_evaluations;
  opt.function_tolerance = settings.relative_tolerance;
  opt.gradient_tolerance = 1e-16;
  opt.parameter_tolerance = settings.parameter_tolerance;
  opt.logging_type = ceres::SILENT;
  opt.minimizer_progress_to_stdout = false;
  opt.num_threads = 1;
  ceres::Solver::Summary summary;
  ceres::Solve(opt, &problem, &summary);
  ExternalSolveReport rep;
  rep.evaluations = int(summary.iterations.size());
  rep.converged = summary.termination_type == ceres::CONVERGENCE;
  rep.message = summary.BriefReport();
  return rep;
}

}  // namespace ccmkit::ccm::detail
