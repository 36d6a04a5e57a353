// NLopt back end of the geodesic solver (compiled only when NLopt is found).

#include <nlopt.h>

#include "ccmkit/ccm/geodesic_backends.hpp"

namespace ccmkit::ccm::detail {
namespace {
struct Objective {
  const std::function<double(const double*, double*)>* f;
  int evaluations;
};
double objective(unsigned /*n*/, const double* x, double* grad, void* data) {
  auto* o = static_cast<Objective*>(data);
  ++o->evaluations;
  return (*o->f)(x, grad);
}
}  // namespace

ExternalSolveReport nlopt_minimize(int n, const std::function<double(const double*, double*)>& f, double* x,
                                   const ExternalBackendSettings& settings) {
  const nlopt_algorithm alg = settings.nlopt_algorithm == NloptAlgorithm::SLSQP ? NLOPT_LD_SLSQP : NLOPT_LD_LBFGS;
  nlopt_opt opt = nlopt_create(alg, unsigned(n));
  ExternalSolveReport rep;
  if (!opt) {
    rep.message = "nlopt_create failed";
    return rep;
  }
  Objective o{&f, 0};
  nlopt_set_min_objective(opt, objective, &o);
  nlopt_set_ftol_rel(opt, settings.relative_tolerance);
  nlopt_set_xtol_rel(opt, settings.parameter_tolerance);
  nlopt_set_maxeval(opt, settings.max_evaluations);
  if (alg == NLOPT_LD_LBFGS) nlopt_set_vector_storage(opt, unsigned(n));
  double value = 0;
  const nlopt_result res = nlopt_optimize(opt, x, &value);
  nlopt_destroy(opt);
  rep.evaluations = o.evaluations;
  // ROUNDOFF_LIMITED: no further progress at double precision, i.e. converged to working accuracy.
  rep.converged = (res > 0 && res != NLOPT_MAXEVAL_REACHED && res != NLOPT_MAXTIME_REACHED) || res == NLOPT_ROUNDOFF_LIMITED;
  rep.message = std::string("nlopt result ") + std::to_string(int(res));
  return rep;
}

}  // namespace ccmkit::ccm::detail
