#pragma once
// Offline CCM synthesis: the sampled conditions solved as LMIs (SDPA or DSDP, src/ccm_sdp.cpp; the default)
// or as an Ipopt NLP (src/ccm_nlp.cpp) on a sample set + dense certification + exchange loop +
// outer bisection over lambda. docs/models.md sec. 2 states the conditions.
//
// Conventions: lambda is the contraction rate [1/s] in C1 (the "2 lambda W" term), eps the margin
// (C1 matrix <= -eps I), w_lower fixed (default 1, C1 is homogeneous in W) and w_upper minimised,
// so w_upper / w_lower is the condition-number bound. The Killing condition (C2): when W depends
// only on unactuated states it holds by structure (B constant); otherwise (sdp back end only) it
// is imposed as linear equalities on W's coefficients at sample points and checked by the
// certificate.

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "ccmkit/offline/certifier.hpp"
#include "ccmkit/offline/dual_metric.hpp"
#include "ccmkit/offline/system_model.hpp"

namespace ccmkit::offline {

struct SynthesisResult;

struct SynthesisSettings {
  std::string solver = "sdp";       // "sdp" (= "sdpa") or "dsdp": sampled LMIs with that SDP solver; "ipopt": NLP with Cholesky slacks
  std::vector<int> metric_states;   // states W depends on (actuated ones only with solver "sdp": C2 imposed); required unless degree = 0
  int degree = 2;                   // total degree of W's monomials, 0..8
  bool rho_form = false;            // also find rho(x) for the rho-form condition (integral law)
  int rho_degree = 2;               // total degree of rho's monomials (rho_form only)
  Eigen::VectorXd region_lower;     // box the certificate is for (required, raw coordinates)
  Eigen::VectorXd region_upper;
  double lambda = 0.0;              // > 0: fixed rate; 0: bisection in [lambda_min, lambda_max]
  double lambda_min = 0.1;
  double lambda_max = 2.0;
  int bisection_steps = 5;          // after lambda_min has been certified
  double condition_cap = 1000.0;    // w_upper / w_lower may not exceed this
  double eps = 0.01;                // certified margin on the condition matrix
  double w_lower = 1.0;
  double nlp_eps_factor = 3.0;      // the NLP imposes eps * factor at the samples (room between samples)
  double nlp_w_lower_factor = 1.02; // and W >= w_lower * factor
  double regularization = 1e-4;     // weight of |coefficients|^2 in the objective (scaled basis)
  // Lower bound delta on diag(L) of the Cholesky slacks. 0 admits every PSD matrix; delta > 0
  // keeps the constraint Jacobian (which is linear in L) away from rank deficiency where a matrix
  // is nearly singular, at the price of a tiny extra margin (diagonal entries >= delta^2).
  double slack_diagonal_min = 0.1;
  int initial_grid = 5;             // initial C1 samples: this many per relevant state (tensor grid, vertices included)
  int bound_grid = 7;               // W-bound samples: this many per metric state
  int max_exchange_rounds = 12;     // NLP solves per lambda
  int violators_per_round = 40;     // worst dense violators (of each kind) added after a failed check
  int ipopt_max_iterations = 400;  // also DSDP's iteration limit per solve
  int killing_samples = 0;          // points where C2 is imposed (sdp, W on actuated states); 0 = automatic
  // A reflection symmetry of the model, one sign per state (empty: none): with S = diag(symmetry),
  // f(S x) = S f(x), A(S x) = S A(x) S, B(S x) spans S range(B(x)) and the box is symmetric (checked
  // at random points; a mismatch throws). Then S W(S x) S is a CCM whenever W is, so the sampled
  // problem (with an S-invariant sample set) has a symmetric optimum and W may be restricted to
  // W(S x) = S W(x) S without loss: a coefficient of monomial m_i at entry (a, b) is kept only where
  // m_i(S x) s_a s_b = m_i(x) (about half of them), and of every sample pair {x, S x} one is kept
  // (the conditions at S x are congruent to those at x). sdp/dsdp only (ipopt ignores it). The
  // certificate still checks the whole box, so a wrong symmetry cannot certify a bad metric.
  std::vector<int> symmetry;
  double time_limit_s = 0.0;        // > 0: no new solve starts after this many seconds (best certified result kept)
  std::string sdp_dump_path;        // non-empty: each LMI problem is written there (SDPA sparse format, last one stays)
  CertifySettings certify;          // the dense check used inside the exchange loop
  int local_search_starts = 8;      // its local maximisation of the violation (from this many worst points)
  int verbosity = 1;                // 0 silent, 1 progress on stderr, 2 also Ipopt output
  // Receives each progress line (verbosity >= 1, no trailing newline) instead of stderr; called
  // from the thread that runs synthesize.
  std::function<void(const std::string& line)> progress;
  // Called with every newly certified best result (larger lambda), e.g. to write it atomically so
  // that an interrupted run keeps the best certified metric so far.
  std::function<void(const SynthesisResult& best)> on_certified;
};

struct SynthesisResult {
  bool certified = false;       // a lambda was certified on the dense set
  std::string message;          // why not, when !certified
  DualMetric metric;            // scaled basis (see polynomial_basis.hpp); use raw_* below for files
  double lambda = 0.0;
  double eps = 0.0;
  double w_lower = 1.0;
  double w_upper = 0.0;         // max eigenvalue of W on the dense set (rounded up)
  Eigen::VectorXd region_lower, region_upper;
  CertificateResult certificate;  // dense check of the returned metric with these bounds
  int nlp_solves = 0;           // solves of either back end
  int solver_iterations = 0;    // interior-point iterations summed over the solves
  std::string solver;
  int c1_samples = 0;
  int bound_samples = 0;
  double seconds = 0.0;
};

/// Throws std::invalid_argument for bad settings (degree out of range, actuated metric state,
/// region not matching nx, lambda range empty, ...). Infeasibility is reported in the result.
SynthesisResult synthesize(const SystemModel& model, const SynthesisSettings& settings);

/// Host evaluation of the condition matrix of a DualMetric (scaled basis) for the NLP's own sample
/// checks. The certificate written to files comes from verify (ccm's conditions), not from this.
PointEvaluator make_point_evaluator(const SystemModel& model, const DualMetric& metric, double lambda, bool rho_form);

/// States on which the condition matrix can depend for a metric in `metric_states`: those that
/// change A(x), and those that change f_v for a metric state v, plus the metric states.
std::vector<int> relevant_states(const SystemModel& model, const std::vector<int>& metric_states,
                                 const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

/// Coefficients in raw coordinates: W_i_raw = W_i / prod_v scale_v^{e_iv} (same monomial order).
std::vector<Eigen::MatrixXd> raw_coefficients(const DualMetric& metric);
std::vector<double> raw_rho_coefficients(const DualMetric& metric);

}  // namespace ccmkit::offline
