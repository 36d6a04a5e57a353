#pragma once
// The three geodesic back ends behind one host interface:
//   Builtin: GeodesicSolver::solve (Newton, allocation-free, CCMKIT_HD);
//   NLopt:   L-BFGS or SLSQP on E(a) with the analytic gradient (optional, CCMKIT_HAVE_NLOPT);
//   Ceres:   Levenberg-Marquardt on r_k = sqrt(w_k) L(gamma_k)^{-1} gamma_s(s_k), W = L L^T, so
//            sum_k |r_k|^2 = E, with the analytic Jacobian (optional, CCMKIT_HAVE_CERES).
// All three minimise the same discretised energy over the same unknowns (geodesic.hpp), so their
// optimal energies agree to the solver tolerances. The optional back ends are compiled in
// separate source files; without the library, calling them throws std::runtime_error and
// geodesic_backend_available() says false (CCMKIT_GPU_ONLY builds have neither).
// Host-only, double only.

#include <Eigen/Core>
#include <functional>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "ccmkit/ccm/geodesic.hpp"

namespace ccmkit::ccm {

enum class GeodesicBackend { Builtin, NLopt, Ceres };
enum class NloptAlgorithm { LBFGS, SLSQP };

const char* to_string(GeodesicBackend b);
bool geodesic_backend_available(GeodesicBackend b);

/// Settings of the library back ends beyond GeodesicSettings (whose degree/nodes define the problem).
struct ExternalBackendSettings {
  NloptAlgorithm nlopt_algorithm = NloptAlgorithm::LBFGS;
  int max_evaluations = 2000;       // NLopt: function evaluations; Ceres: iterations
  double relative_tolerance = 1e-15;  // NLopt ftol_rel / Ceres function_tolerance
  double parameter_tolerance = 1e-12; // NLopt xtol_rel / Ceres parameter_tolerance
};

struct ExternalSolveReport {
  int evaluations = 0;
  bool converged = false;
  std::string message;
};

namespace detail {
/// Minimise f(x) (returns value, writes gradient when grad != null) from x in place. Defined in
/// geodesic_nlopt.cpp (or throws when NLopt is missing).
ExternalSolveReport nlopt_minimize(int n, const std::function<double(const double* x, double* grad)>& f, double* x,
                                   const ExternalBackendSettings& settings);
/// Minimise sum r(x)^2 from x in place. fun(x, r, J) writes residuals r (m) and, when J != null,
/// the row-major m x n Jacobian; returns false where r is undefined. Defined in geodesic_ceres.cpp.
ExternalSolveReport ceres_least_squares(int n, int m, const std::function<bool(const double* x, double* r, double* J)>& fun,
                                        double* x, const ExternalBackendSettings& settings);
}  // namespace detail

/// Residuals r_k = sqrt(w_k) L_k^{-1} g_k (NX per node, node-major) and their Jacobian with respect
/// to the unknowns (row-major (NX nodes) x n). With y = L^{-1} g and X_i = L^{-1} (dW/dx_i) L^{-T},
///   d y / d a_{j,i} = phi'_j L^{-1} e_i - phi_j Phi(X_i) y,
/// Phi = lower triangle with halved diagonal (derivative of the Cholesky factor: L^{-1} dL = Phi(L^{-1} dW L^{-T})).
template <int NX, int MaxDegree, int MaxNodes, int MaxTerms>
bool geodesic_residuals(const GeodesicSolver<double, NX, MaxDegree, MaxNodes>& solver,
                        const PolynomialDualMetric<double, NX, MaxTerms>& metric, const Vec<double, NX>& x_start,
                        const Vec<double, NX>& x_end, const double* a, double* r, double* J) {
  using MatN = Mat<double, NX, NX>;
  const int n = solver.unknowns();
  GeodesicResult<double, NX, MaxDegree> curve;
  curve.degree = solver.degree();
  curve.start = x_start;
  curve.end = x_end;
  for (int j = 2; j <= solver.degree(); ++j)
    for (int i = 0; i < NX; ++i) curve.interior[j - 2](i) = a[(j - 2) * NX + i];
  for (int k = 0; k < solver.nodes(); ++k) {
    Vec<double, NX> gamma, g;
    solver.point_at_node(curve, k, gamma, g);
    MatN W, L;
    MatN dW[NX];
    metric.W_and_gradient(gamma, W, dW);
    if (!cholesky(W, L)) return false;
    const double sw = std::sqrt(solver.weight(k));
    Vec<double, NX> y = g;
    solve_lower_in_place(L, y);
    for (int i = 0; i < NX; ++i) r[k * NX + i] = sw * y(i);
    if (!J) continue;
    // L^{-1} as a matrix for the Jacobian.
    MatN Linv;
    for (int c = 0; c < NX; ++c) {
      Vec<double, NX> e = Vec<double, NX>::Zero();
      e(c) = 1;
      solve_lower_in_place(L, e);
      Linv.col(c) = e;
    }
    Mat<double, NX, NX> PhiXy;  // column i: Phi(X_i) y
    for (int i = 0; i < NX; ++i) {
      MatN X = Linv * dW[i] * Linv.transpose();
      MatN Phi = X.template triangularView<Eigen::StrictlyLower>();
      Phi.diagonal() = 0.5 * X.diagonal();
      PhiXy.col(i) = Phi * y;
    }
    for (int j = 2; j <= solver.degree(); ++j)
      for (int i = 0; i < NX; ++i) {
        const int col = (j - 2) * NX + i;
        const Vec<double, NX> d = solver.basis_derivative(k, j) * Linv.col(i) - solver.basis(k, j) * PhiXy.col(i);
        for (int q = 0; q < NX; ++q) J[(k * NX + q) * n + col] = sw * d(q);
      }
  }
  return true;
}

/// Solves the geodesic with the chosen back end; the result has the same meaning for all three
/// (iterations = Newton iterations for Builtin, function evaluations / LM iterations otherwise).
/// Throws std::runtime_error for a back end this build does not have; never for bad numerics
/// (non-convergence is reported in the result).
template <int NX, int MaxDegree, int MaxNodes, int MaxTerms>
void solve_geodesic(GeodesicBackend backend, const GeodesicSolver<double, NX, MaxDegree, MaxNodes>& solver,
                    const PolynomialDualMetric<double, NX, MaxTerms>& metric, const Vec<double, NX>& x_start,
                    const Vec<double, NX>& x_end, std::type_identity_t<const GeodesicResult<double, NX, MaxDegree>*> warm,
                    GeodesicResult<double, NX, MaxDegree>& out, const ExternalBackendSettings& ext = {}) {
  if (backend == GeodesicBackend::Builtin) {
    solver.solve(metric, x_start, x_end, warm, out);
    return;
  }
  const int n = solver.unknowns();
  Eigen::VectorXd a = Eigen::VectorXd::Zero(n);
  if (warm && warm->degree == solver.degree())
    for (int j = 2; j <= solver.degree(); ++j)
      for (int i = 0; i < NX; ++i) a((j - 2) * NX + i) = warm->interior[j - 2](i);
  ExternalSolveReport rep;
  if (n > 0 && !metric.is_constant()) {
    if (backend == GeodesicBackend::NLopt) {
      rep = detail::nlopt_minimize(
          n,
          [&](const double* x, double* grad) {
            double e = 0;
            if (!solver.energy_and_gradient(metric, x_start, x_end, x, e, grad)) {
              if (grad)
                for (int u = 0; u < n; ++u) grad[u] = 0;
              return 1e300;  // outside the PD region: reject
            }
            return e;
          },
          a.data(), ext);
    } else {
      rep = detail::ceres_least_squares(
          n, NX * solver.nodes(),
          [&](const double* x, double* r, double* J) { return geodesic_residuals(solver, metric, x_start, x_end, x, r, J); },
          a.data(), ext);
    }
  } else {
    a.setZero();
    rep.converged = true;
  }
  out.degree = solver.degree();
  out.start = x_start;
  out.end = x_end;
  for (int j = 2; j <= solver.degree(); ++j)
    for (int i = 0; i < NX; ++i) out.interior[j - 2](i) = a((j - 2) * NX + i);
  double e = 0;
  out.metric_positive_definite = solver.energy_and_gradient(metric, x_start, x_end, a.data(), e, nullptr);
  out.energy = e;
  // validity from the speeds at the nodes
  double lo = 0, hi = 0;
  for (int k = 0; k < solver.nodes(); ++k) {
    Vec<double, NX> gamma, g;
    solver.point_at_node(out, k, gamma, g);
    Mat<double, NX, NX> Minv;
    if (!metric.M(gamma, Minv)) {
      out.metric_positive_definite = false;
      break;
    }
    const double sp = g.dot(Minv * g);
    if (k == 0 || sp < lo) lo = sp;
    if (k == 0 || sp > hi) hi = sp;
  }
  out.validity = e > 0 ? (hi - lo) / e : 0.0;
  out.iterations = rep.evaluations;
  out.decrement = 0;
  out.converged = rep.converged && out.metric_positive_definite;
}

}  // namespace ccmkit::ccm
