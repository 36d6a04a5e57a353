#pragma once
// Dense certification of a dual metric on a box: the CCM condition (C1, or its rho form) and the
// bounds w_lower I <= W <= w_upper I are checked at a tensor grid, at >= 1e5 Halton points and at
// every vertex of the box. Margin convention (also the "worst_margin" of the metric file):
//
//   margin(x) = min( -eps - lambda_max(C1(x)),  lambda_min(W(x)) - w_lower,  w_upper - lambda_max(W(x)),
//                    max(1, lambda_max(W(x))) - max_j |K_j(x)|_max / tol_K )
//
// so margin >= 0 at every checked point means C1 holds with margin eps, the bounds hold there and
// the Killing matrices K_j = B_perp^T (d_{b_j} W - (db_j/dx) W - W (db_j/dx)^T) B_perp (C2) vanish
// to the relative tolerance tol_K (they are evaluated only where C2 does not hold by structure).
// This is a sampled certificate (as in the published practice), not a proof between the points.
// Where a dense grid is out of reach (10 states), local_search_starts > 0 adds a local
// maximisation of the violation: from the worst points found, NLopt's bound-constrained BOBYQA
// minimises margin(x) over the box; the lowest margin it reaches (and where) is reported
// separately and folded into worst_margin.

#include <Eigen/Core>
#include <functional>
#include <limits>
#include <vector>

namespace ccmkit::offline {

/// Conditions at one state: the largest eigenvalue of the condition matrix (C1 block
/// B_perp^T(-d_f W + A W + W A^T + 2 lambda W)B_perp, or the rho-form matrix) and the extreme
/// eigenvalues of W.
struct PointConditions {
  double condition_max_eig = 0.0;
  double w_min_eig = 0.0;
  double w_max_eig = 0.0;
  double killing_max_abs = -1.0;  // max_j of the largest |entry| of K_j(x) (C2); < 0: not evaluated (C2 holds by structure)
};
/// Must be callable concurrently from several threads.
using PointEvaluator = std::function<PointConditions(const Eigen::VectorXd& x)>;

struct CertifySettings {
  long quasi_random_points = 100000;  // Halton points in the box (at least 1e5 for a certificate)
  long grid_budget = 20000;           // tensor grid: the largest g with g^d <= budget per grid dimension (g >= 2)
  bool vertices = true;               // all 2^nx vertices (nx <= 16)
  int threads = 2;                    // worker threads (std::thread)
  int keep_worst = 64;                // how many worst points of each kind to return
  bool progress = false;              // progress lines on stderr
  std::vector<int> grid_dims;         // dimensions of the tensor grid; empty = all (others at the centre)
  double killing_tolerance = 1e-7;    // tol_K: C2 passes where max |K_j| <= tol_K * max(1, lambda_max(W))
  int local_search_starts = 0;        // > 0: local minimisation of margin(x) from this many worst points
  int local_search_evaluations = 300; // evaluation budget of each local search
};

struct ScoredPoint {
  double margin = 0.0;
  Eigen::VectorXd x;
};

struct CertificateResult {
  long points_checked = 0;
  double worst_margin = 0.0;  // min over points of margin(x)
  Eigen::VectorXd worst_point;
  double worst_condition_margin = 0.0;  // min of -eps - lambda_max(C1)
  double worst_lower_margin = 0.0;      // min of lambda_min(W) - w_lower
  double worst_upper_margin = 0.0;      // min of w_upper - lambda_max(W)
  double worst_killing_violation = 0.0; // max of max_j |K_j| (C2)
  double w_min = 0.0;                   // min over points of lambda_min(W)
  double w_max = 0.0;                   // max over points of lambda_max(W)
  std::vector<ScoredPoint> worst_condition;  // most negative condition margins, ascending
  std::vector<ScoredPoint> worst_bounds;     // most negative min(lower, upper) bound margins, ascending
  // Local search (local_search_starts > 0): evaluations spent, lowest margin reached and where.
  long local_evaluations = 0;
  double local_worst_margin = std::numeric_limits<double>::infinity();
  Eigen::VectorXd local_worst_point;
  bool passed() const { return worst_margin >= 0.0; }
};

/// The dense point set (grid, Halton, vertices) of a box, in that order.
std::vector<Eigen::VectorXd> dense_points(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                          const CertifySettings& settings);

/// Radical-inverse Halton point number `index` (>= 1) in [0,1)^dim (dim <= 16).
Eigen::VectorXd halton_point(long index, int dim);

/// Checks every dense point. Throws std::invalid_argument for an empty or inverted box or eps < 0.
CertificateResult certify_region(const PointEvaluator& eval, const Eigen::VectorXd& lower, const Eigen::VectorXd& upper,
                                 double eps, double w_lower, double w_upper, const CertifySettings& settings);

}  // namespace ccmkit::offline
