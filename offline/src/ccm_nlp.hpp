#pragma once
// Internal: the CCM synthesis nonlinear program handed to Ipopt (see ccm_nlp.cpp for the
// formulation). Not installed; the public entry point is synthesis.hpp.

#include <Eigen/Core>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

namespace ccmkit::offline::detail {

/// Everything the NLP needs, already linearised in the decision variables. The caller (synthesis.cpp)
/// assembles it from the system, the basis and the sample sets.
///
/// Decision vector z = [c (n_coef) | w_upper | rho (n_rho) | per C1 sample: L (tm) | per bound sample: L_lo, L_hi (tn each)].
///  - c: W coefficients, monomial-major, then the lower-triangle pairs (a >= b) of the symmetric matrix;
///  - per C1 sample k: F_k(c, rho) = G_k [c; rho] - eps I (packed lower triangle, tm = m(m+1)/2 entries,
///    G_k = minus the condition matrix as a linear map), constrained F_k = L L^T;
///  - per bound sample j: W(x_j) - w_lower I = L_lo L_lo^T and w_upper I - W(x_j) = L_hi L_hi^T.
struct NlpData {
  int nx = 0;       // state dimension (size of W)
  int m = 0;        // size of the condition matrix (nx - nu for C1, nx for the rho form)
  int n_coef = 0;   // number of W coefficient variables
  int n_rho = 0;    // number of rho coefficient variables (0 unless rho form)
  int n_monomials = 0;
  double eps = 0.0;          // margin on the condition matrix
  double w_lower = 1.0;      // lower bound imposed on W at the bound samples
  double w_upper_cap = 1e6;  // upper bound on the variable w_upper (condition cap)
  double regularization = 1e-4;  // weight of sum c^2 (and rho^2) in the objective
  double slack_diagonal_min = 0.0;  // lower bound delta on diag(L) of every slack factor
  std::vector<Eigen::MatrixXd> cond_maps;   // per C1 sample: tm x (n_coef + n_rho)
  std::vector<Eigen::VectorXd> bound_monomials;  // per bound sample: monomial values m_i(x_j)
  // Initial guess of the coefficient variables (n_coef + n_rho, c then rho).
  Eigen::VectorXd initial_coefficients;
  int max_iterations = 500;
  double tolerance = 1e-7;
  int print_level = 0;
  // Linear equalities E [c; rho] = 0 (the Killing condition C2 at samples, sdp back end only):
  // rows x (n_coef + n_rho); empty = none.
  Eigen::MatrixXd equalities;
};

struct NlpResult {
  bool success = false;     // Ipopt reported an (acceptable) optimum and the constraints hold
  bool infeasible = false;  // the solver proved (or reported) the constraints infeasible
  bool iteration_limit = false;
  std::string status;       // Ipopt's return status, as text
  int iterations = 0;
  double w_upper = 0.0;
  double max_constraint_violation = 0.0;
  Eigen::VectorXd coefficients;  // n_coef + n_rho (c then rho)
};

/// Packed lower-triangle size and index (row-major lower triangle: (r, c), c <= r).
constexpr int tri_size(int p) { return p * (p + 1) / 2; }
constexpr int tri_index(int r, int c) { return r * (r + 1) / 2 + c; }

NlpResult solve_ccm_nlp(const NlpData& data);

/// The same sampled conditions as linear matrix inequalities in [c; rho; w_upper] (no slacks),
/// minimising w_upper, solved by DSDP's interior point (ccm_sdp.cpp). `iterations` are DSDP's.
NlpResult solve_ccm_sdp(const NlpData& data);
/// The same LMI problem solved by SDPA (primal-dual interior point).
NlpResult solve_ccm_sdpa(const NlpData& data);

/// Writes the LMI problem of solve_ccm_sdp in SDPA sparse format (variables [t; w_upper] after
/// eliminating the equalities), so that the stand-alone solvers (sdpa, csdp, dsdp5) can be timed
/// on exactly the same problem.
void write_sdpa_sparse(const NlpData& data, std::ostream& os);

}  // namespace ccmkit::offline::detail

namespace ccmkit::offline::detail {
/// Test hook: largest relative error of the NLP's analytic constraint Jacobian and Lagrangian
/// Hessian against central finite differences at the point z (full decision vector) with
/// multipliers y and objective factor sigma. Returns {jacobian_error, hessian_error}.
std::pair<double, double> nlp_derivative_errors(const NlpData& data, const Eigen::VectorXd& z, const Eigen::VectorXd& y,
                                                double sigma);
/// Test hook: number of variables and constraints of the NLP.
std::pair<int, int> nlp_dimensions(const NlpData& data);
}  // namespace ccmkit::offline::detail
