#pragma once
// Pseudospectral geodesics (Leung & Manchester, ACC 2017; docs/models.md sec. 2) with the built-in
// allocation-free __host__ __device__ Newton solver.
//
// Curve: gamma(s) = sum_{j=0}^{D} c_j T_j(2 s - 1), s in [0, 1], gamma(0) = x_start (the nominal
// state x*), gamma(1) = x_end (the actual state x). The endpoint constraints are eliminated by
// writing the same polynomial space as
//     gamma(s) = x_start + s dx + sum_{j=2}^{D} a_j phi_j(s),    dx = x_end - x_start,
//     phi_j(s) = T_j(t) - (1 + t)/2 - (-1)^j (1 - t)/2,  t = 2 s - 1  (phi_j(0) = phi_j(1) = 0),
// so the unknowns are a_2..a_D (NX each; n = NX (D - 1) in all) and a = 0 is the straight line.
// Energy (Riemannian energy, no factor 1/2):
//     E(a) = sum_k w_k gamma_s(s_k)^T M(gamma(s_k)) gamma_s(s_k)
// with Clenshaw-Curtis weights w_k (sum 1) at the Chebyshev-Gauss-Lobatto nodes s_k.
// Gradient and exact Hessian use dM/dx_i = -M (dW/dx_i) M and the second derivatives of the
// polynomial W; the Newton step falls back to the Gauss-Newton matrix sum w_k 2 phi'_j phi'_l M
// (always positive definite) where the Hessian is not, followed by an Armijo backtracking search.
//
// The inner loop never throws and never allocates: capacities MaxDegree and MaxNodes are
// compile-time, degree and node count are run-time settings (validated on the host when the
// solver is constructed).

#include <limits>
#include <stdexcept>
#include <string>

#include "ccmkit/ccm/chebyshev.hpp"
#include "ccmkit/ccm/metric.hpp"
#include "ccmkit/ccm/small_linalg.hpp"

namespace ccmkit::ccm {

/// Machine epsilon of float / double usable in device code without --expt-relaxed-constexpr.
template <class S>
CCMKIT_HD constexpr S machine_epsilon() {
  return sizeof(S) <= 4 ? S(1.1920928955078125e-7) : S(2.220446049250313e-16);
}

/// Settings of the geodesic solvers (all back ends). Defaults follow the published practice
/// (D = 2-3, 7-9 nodes) with one more node for quadrature accuracy.
struct GeodesicSettings {
  int degree = 3;      // D: Chebyshev degree of each coordinate of gamma (>= 1; 1 = straight line)
  int nodes = 8;       // number of Chebyshev-Gauss-Lobatto nodes (>= degree + 1)
  int max_iterations = 20;  // Newton iteration budget (built-in) / evaluation budget scale (others)
  // Converged when the Newton decrement g^T H^{-1} g <= tolerance * E (about 2 (E - E*) / E, the
  // relative energy error). Floored at 10 machine epsilon of the scalar in use.
  double tolerance = 1e-12;
  bool constant_metric_fast_path = true;  // constant W: return the straight line without iterating
};

/// A geodesic: its defining coefficients plus the solver's report.
template <class S, int NX, int MaxDegree>
struct GeodesicResult {
  static_assert(MaxDegree >= 1, "MaxDegree >= 1");
  using State = Vec<S, NX>;
  static constexpr int kMaxInterior = MaxDegree > 1 ? MaxDegree - 1 : 1;

  int degree = 0;           // D used
  State start = State::Zero();   // gamma(0) = x_start
  State end = State::Zero();     // gamma(1) = x_end
  State interior[kMaxInterior];  // a_2..a_D (a_j in interior[j - 2])

  S energy = S(0);        // E at the returned coefficients
  S validity = S(0);      // (max_k - min_k of gamma_s^T M gamma_s at the nodes) / E; 0 at an exact geodesic
  S decrement = S(0);     // last Newton decrement g^T H^{-1} g (relative: divide by energy)
  int iterations = 0;     // Newton iterations (built-in), function evaluations (others)
  bool converged = false;
  // false: W was not positive definite somewhere on the curve, or so close to singular that
  // E = int gamma_s^T W^{-1} gamma_s ds overflowed (result unusable either way).
  bool metric_positive_definite = true;

  CCMKIT_HD GeodesicResult() {
    for (int j = 0; j < kMaxInterior; ++j) interior[j].setZero();
  }

  /// gamma(s) and gamma_s(s) at any s in [0, 1].
  CCMKIT_HD void evaluate(S s, State& gamma, State& gamma_s) const {
    S Tv[MaxDegree + 1];
    S dTv[MaxDegree + 1];
    const S t = S(2) * s - S(1);
    chebyshev_values_and_derivatives(t, degree, Tv, dTv);
    const State dx = end - start;
    gamma = start + s * dx;
    gamma_s = dx;
    for (int j = 2; j <= degree; ++j) {
      const S lin = (j % 2 == 0) ? S(1) : t;  // (1+t)/2 + (-1)^j (1-t)/2
      const S dlin = (j % 2 == 0) ? S(0) : S(1);
      gamma += interior[j - 2] * (Tv[j] - lin);
      gamma_s += interior[j - 2] * (S(2) * (dTv[j] - dlin));
    }
  }
};

/// How the quadrature nodes of one geodesic are shared among cooperating threads. The solver's
/// per-node sums (energy, gradient, Hessian, node speeds) run over k = first(), first() + stride(),
/// ... and are then combined with sum() / min() / max() / all(), after which every participant holds
/// the same totals and runs the same Newton iteration (redundantly, so no participant waits for a
/// broadcast). SerialNodes, one thread doing every node, is the CPU's and the one-thread-per-sample
/// GPU mapping; the CUDA back end supplies a warp-group version (rmppi/cuda/node_group.cuh).
struct SerialNodes {
  CCMKIT_HD int first() const { return 0; }
  CCMKIT_HD int stride() const { return 1; }
  template <class S>
  CCMKIT_HD void sum(S* /*values*/, int /*n*/) const {}
  template <class S>
  CCMKIT_HD S min(S v) const {
    return v;
  }
  template <class S>
  CCMKIT_HD S max(S v) const {
    return v;
  }
  CCMKIT_HD bool all(bool ok) const { return ok; }
};

/// Built-in Newton geodesic solver. Construct on the host (validates settings, tabulates nodes,
/// weights and basis values); the object is trivially copyable and its solve() is CCMKIT_HD.
template <class S, int NX, int MaxDegree = 5, int MaxNodes = 12>
class GeodesicSolver {
 public:
  static_assert(MaxDegree >= 1 && MaxNodes >= 2, "GeodesicSolver capacities");
  using State = Vec<S, NX>;
  using Result = GeodesicResult<S, NX, MaxDegree>;
  static constexpr int kMaxUnknowns = NX * (MaxDegree > 1 ? MaxDegree - 1 : 1);

  GeodesicSolver() : GeodesicSolver(GeodesicSettings{}) {}

  explicit GeodesicSolver(const GeodesicSettings& settings) {
    if (settings.degree < 1 || settings.degree > MaxDegree)
      throw std::invalid_argument("GeodesicSettings.degree = " + std::to_string(settings.degree) +
                                  ", expected 1 <= degree <= MaxDegree = " + std::to_string(MaxDegree));
    if (settings.nodes < settings.degree + 1 || settings.nodes > MaxNodes || settings.nodes < 2)
      throw std::invalid_argument("GeodesicSettings.nodes = " + std::to_string(settings.nodes) + ", expected degree + 1 = " +
                                  std::to_string(settings.degree + 1) + " <= nodes <= MaxNodes = " +
                                  std::to_string(MaxNodes));
    if (settings.max_iterations < 0)
      throw std::invalid_argument("GeodesicSettings.max_iterations = " + std::to_string(settings.max_iterations) +
                                  ", expected >= 0");
    if (!(settings.tolerance > 0) || !(settings.tolerance < 1))
      throw std::invalid_argument("GeodesicSettings.tolerance = " + std::to_string(settings.tolerance) +
                                  ", expected 0 < tolerance < 1");
    degree_ = settings.degree;
    n_nodes_ = settings.nodes;
    max_iterations_ = settings.max_iterations;
    const double floor = 10.0 * double(std::numeric_limits<S>::epsilon());
    tolerance_ = S(settings.tolerance > floor ? settings.tolerance : floor);
    fast_path_ = settings.constant_metric_fast_path;
    double sd[MaxNodes];
    double wd[MaxNodes];
    cgl_nodes_unit(n_nodes_, sd);
    clenshaw_curtis_weights_unit(n_nodes_, wd);
    for (int k = 0; k < MaxNodes; ++k) {
      s_[k] = S(0);
      w_[k] = S(0);
      for (int j = 0; j <= MaxDegree; ++j) phi_[k][j] = dphi_[k][j] = S(0);
    }
    for (int k = 0; k < n_nodes_; ++k) {
      s_[k] = S(sd[k]);
      w_[k] = S(wd[k]);
      double Tv[MaxDegree + 1];
      double dTv[MaxDegree + 1];
      const double t = 2.0 * sd[k] - 1.0;
      chebyshev_values_and_derivatives(t, degree_, Tv, dTv);
      for (int j = 2; j <= degree_; ++j) {
        const double lin = (j % 2 == 0) ? 1.0 : t;
        const double dlin = (j % 2 == 0) ? 0.0 : 1.0;
        phi_[k][j] = S(Tv[j] - lin);
        dphi_[k][j] = S(2.0 * (dTv[j] - dlin));
      }
    }
  }

  CCMKIT_HD int degree() const { return degree_; }
  CCMKIT_HD int nodes() const { return n_nodes_; }
  CCMKIT_HD int unknowns() const { return NX * (degree_ - 1); }
  CCMKIT_HD S node(int k) const { return s_[k]; }
  CCMKIT_HD S weight(int k) const { return w_[k]; }
  /// Endpoint-eliminated basis phi_j(s_k) and d phi_j / ds (s_k), j = 2..degree.
  CCMKIT_HD S basis(int k, int j) const { return phi_[k][j]; }
  CCMKIT_HD S basis_derivative(int k, int j) const { return dphi_[k][j]; }

  /// gamma(s_k) and gamma_s(s_k) of a result at quadrature node k (tabulated basis, no recurrence).
  CCMKIT_HD void point_at_node(const Result& r, int k, State& gamma, State& gamma_s) const {
    const State dx = r.end - r.start;
    gamma = r.start + s_[k] * dx;
    gamma_s = dx;
    for (int j = 2; j <= r.degree; ++j) {
      gamma += r.interior[j - 2] * phi_[k][j];
      gamma_s += r.interior[j - 2] * dphi_[k][j];
    }
  }

  /// E(a) for flattened unknowns a[(j - 2) NX + i]; grad (may be null) receives dE/da. Returns
  /// false when W is not positive definite at some node (E then undefined).
  template <int MaxTerms>
  CCMKIT_HD bool energy_and_gradient(const PolynomialDualMetric<S, NX, MaxTerms>& metric, const State& x_start,
                                     const State& x_end, const S* a, S& energy, S* grad) const {
    return evaluate_<MaxTerms, false>(SerialNodes{}, metric, x_start, x_end, a, energy, grad, nullptr, nullptr, nullptr,
                                      nullptr);
  }

  /// E, gradient and exact Hessian (row-major n x n, n = unknowns()).
  template <int MaxTerms>
  CCMKIT_HD bool energy_gradient_hessian(const PolynomialDualMetric<S, NX, MaxTerms>& metric, const State& x_start,
                                         const State& x_end, const S* a, S& energy, S* grad, S* hess) const {
    return evaluate_<MaxTerms, true>(SerialNodes{}, metric, x_start, x_end, a, energy, grad, hess, nullptr, nullptr,
                                     nullptr);
  }

  /// Solves for the geodesic from x_start (nominal) to x_end (actual). warm (may be null): a
  /// previous geodesic whose interior coefficients start the iteration (same degree required,
  /// otherwise ignored); the straight line otherwise. Never throws.
  /// `group` shares the node sums among cooperating threads (SerialNodes: this thread alone).
  template <int MaxTerms, class Group = SerialNodes>
  CCMKIT_HD void solve(const PolynomialDualMetric<S, NX, MaxTerms>& metric, const State& x_start, const State& x_end,
                       const Result* warm, Result& out, const Group& group = Group{}) const {
    const int n = unknowns();
    out.degree = degree_;
    out.start = x_start;
    out.end = x_end;
    out.iterations = 0;
    out.converged = false;
    out.decrement = S(0);
    out.metric_positive_definite = true;
    S a[kMaxUnknowns];
    for (int u = 0; u < kMaxUnknowns; ++u) a[u] = S(0);
    const bool use_warm = warm != nullptr && warm->degree == degree_;
    if (use_warm)
      for (int j = 2; j <= degree_; ++j)
        for (int i = 0; i < NX; ++i) a[(j - 2) * NX + i] = warm->interior[j - 2](i);

    if (fast_path_ && metric.is_constant()) {
      // Constant metric: the geodesic is the straight line, E = dx^T M dx exactly.
      for (int u = 0; u < kMaxUnknowns; ++u) a[u] = S(0);
      S e;
      S spread_lo, spread_hi;
      out.metric_positive_definite = evaluate_<MaxTerms, false>(group, metric, x_start, x_end, a, e, nullptr, nullptr,
                                                                 nullptr, &spread_lo, &spread_hi);
      store_(a, out);
      out.energy = e;
      out.validity = S(0);
      out.converged = out.metric_positive_definite;
      return;
    }

    S grad[kMaxUnknowns];
    S hess[kMaxUnknowns * kMaxUnknowns];
    S gn[kMaxUnknowns * kMaxUnknowns];
    S step[kMaxUnknowns];
    S trial[kMaxUnknowns];
    S energy = S(0);
    S lo = S(0), hi = S(0);  // node speeds of the current iterate (validity)
    bool ok = evaluate_<MaxTerms, true>(group, metric, x_start, x_end, a, energy, grad, hess, gn, &lo, &hi);
    if (!ok && use_warm) {  // a bad warm start: fall back to the straight line
      for (int u = 0; u < kMaxUnknowns; ++u) a[u] = S(0);
      ok = evaluate_<MaxTerms, true>(group, metric, x_start, x_end, a, energy, grad, hess, gn, &lo, &hi);
    }
    if (!ok) {
      out.metric_positive_definite = false;
      store_(a, out);
      out.energy = energy;
      out.validity = S(0);
      return;
    }
    if (n == 0 || !(energy > S(0))) {  // straight line only, or x_start == x_end
      finish_(a, out, energy, true, lo, hi);
      return;
    }
    for (int it = 0; it < max_iterations_; ++it) {
      // Newton direction, Gauss-Newton where the Hessian is not positive definite.
      if (!cholesky_in_place(hess, n)) {
        for (int u = 0; u < n * n; ++u) hess[u] = gn[u];
        if (!cholesky_in_place(hess, n)) break;  // only with a degenerate basis; keep the iterate
      }
      for (int u = 0; u < n; ++u) step[u] = -grad[u];
      cholesky_solve_in_place(hess, n, step);
      S slope = S(0);  // g^T step = -decrement
      for (int u = 0; u < n; ++u) slope += grad[u] * step[u];
      const S decrement = -slope;
      out.decrement = decrement;
      if (!(decrement > S(0)) || decrement <= tolerance_ * energy) {
        out.converged = decrement == decrement;  // not NaN
        break;
      }
      // Armijo backtracking on E.
      S t = S(1);
      bool accepted = false;
      S e_trial = S(0);
      for (int ls = 0; ls < 30; ++ls) {
        for (int u = 0; u < n; ++u) trial[u] = a[u] + t * step[u];
        if (evaluate_<MaxTerms, false>(group, metric, x_start, x_end, trial, e_trial, nullptr, nullptr, nullptr, nullptr,
                                       nullptr) &&
            e_trial <= energy + S(1e-4) * t * slope) {
          accepted = true;
          break;
        }
        t *= S(0.5);
      }
      out.iterations = it + 1;
      if (!accepted) {
        // No decrease at the precision of S: the iterate is optimal to working accuracy when the
        // decrement is at the rounding level of E.
        out.converged = decrement <= S(1e3) * machine_epsilon<S>() * energy;
        break;
      }
      for (int u = 0; u < n; ++u) a[u] = trial[u];
      ok = evaluate_<MaxTerms, true>(group, metric, x_start, x_end, a, energy, grad, hess, gn, &lo, &hi);
      if (!ok) break;  // cannot happen: trial was PD at every node
    }
    finish_(a, out, energy, out.converged, lo, hi);
  }

 private:
  CCMKIT_HD void finish_(const S* a, Result& out, S energy, bool converged, S lo, S hi) const {
    store_(a, out);
    out.energy = energy;
    out.validity = energy > S(0) ? (hi - lo) / energy : S(0);
    out.converged = converged;
  }

  CCMKIT_HD void store_(const S* a, Result& out) const {
    for (int j = 2; j <= degree_; ++j)
      for (int i = 0; i < NX; ++i) out.interior[j - 2](i) = a[(j - 2) * NX + i];
  }

  // One pass over the nodes. kSecond: also the Hessian (hess) and, when gn != null, the
  // Gauss-Newton matrix. speed_lo/hi (may be null): min / max of gamma_s^T M gamma_s at the nodes.
  // Every participant of `group` calls this with the same arguments and returns the same totals.
  template <int MaxTerms, bool kSecond, class Group>
  CCMKIT_HD bool evaluate_(const Group& group, const PolynomialDualMetric<S, NX, MaxTerms>& metric, const State& x_start,
                           const State& x_end, const S* a, S& energy, S* grad, S* hess, S* gn, S* speed_lo,
                           S* speed_hi) const {
    const int n = unknowns();
    const int D = degree_;
    const int n_dep = metric.basis.n_dep;
    const State dx = x_end - x_start;
    energy = S(0);
    if (grad)
      for (int u = 0; u < n; ++u) grad[u] = S(0);
    if (kSecond) {
      for (int u = 0; u < n * n; ++u) hess[u] = S(0);
      if (gn)
        for (int u = 0; u < n * n; ++u) gn[u] = S(0);
    }
    bool pd = true;  // W positive definite at this participant's nodes
    S lo = S(3.0e38), hi = S(-3.0e38);  // identities of min / max (finite in float and double)
    for (int k = group.first(); k < n_nodes_; k += group.stride()) {
      State gamma = x_start + s_[k] * dx;
      State g = dx;
      for (int j = 2; j <= D; ++j)
        for (int i = 0; i < NX; ++i) {
          gamma(i) += a[(j - 2) * NX + i] * phi_[k][j];
          g(i) += a[(j - 2) * NX + i] * dphi_[k][j];
        }
      S m[MaxTerms];
      S dm[MaxTerms][NX];
      S d2m[MaxTerms][NX][NX];
      if (kSecond)
        metric.basis.values_d2(gamma, m, dm, d2m);
      else
        metric.basis.values_d1(gamma, m, dm);
      Mat<S, NX, NX> W = Mat<S, NX, NX>::Zero();
      for (int t = 0; t < metric.basis.n_terms; ++t) W += metric.coefficient[t] * m[t];
      Mat<S, NX, NX> L;
      if (!cholesky(W, L)) {
        pd = false;  // E is undefined; keep going so that every participant reaches the sums
        continue;
      }
      const State v = cholesky_solve(L, g);  // v = M g
      const S e_k = g.dot(v);
      energy += w_[k] * e_k;
      lo = e_k < lo ? e_k : lo;
      hi = e_k > hi ? e_k : hi;
      if (!grad && !kSecond) continue;
      // u_al = dW/dx_{dep[al]} v, r_al = v^T dW_al v.
      State Cv[MaxTerms];
      for (auto& c : Cv) c.setZero();  // (only n_terms are used; zeroed so GCC can see that)
      S vCv[MaxTerms] = {};
      for (int t = 0; t < metric.basis.n_terms; ++t) {
        Cv[t] = metric.coefficient[t] * v;
        vCv[t] = v.dot(Cv[t]);
      }
      State u_al[NX];
      S r_al[NX];
      for (int al = 0; al < n_dep; ++al) {
        u_al[al].setZero();
        r_al[al] = S(0);
        for (int t = 0; t < metric.basis.n_terms; ++t) {
          u_al[al] += Cv[t] * dm[t][al];
          r_al[al] += vCv[t] * dm[t][al];
        }
      }
      // Gradient: dE/da_{j,i} = sum_k w_k [2 phi'_j v_i - phi_j v^T dW_i v].
      if (grad) {
        for (int j = 2; j <= D; ++j) {
          for (int i = 0; i < NX; ++i) grad[(j - 2) * NX + i] += w_[k] * S(2) * dphi_[k][j] * v(i);
          for (int al = 0; al < n_dep; ++al) grad[(j - 2) * NX + metric.basis.dep[al]] -= w_[k] * phi_[k][j] * r_al[al];
        }
      }
      if (!kSecond) continue;
      // Hessian per node, with M = W^{-1}, p_m = M u_m, P(i, m) = p_m(i), Q(i, m) = 2 u_i^T M u_m - v^T d2W_im v:
      //   H_{(j,i),(l,m)} += w_k [2 phi'_j phi'_l M_im - 2 phi'_j phi_l P(i,m) - 2 phi_j phi'_l P(m,i) + phi_j phi_l Q(i,m)].
      const Mat<S, NX, NX> M = cholesky_inverse(L);
      Mat<S, NX, NX> P = Mat<S, NX, NX>::Zero();
      Mat<S, NX, NX> Q = Mat<S, NX, NX>::Zero();
      for (int al = 0; al < n_dep; ++al) P.col(metric.basis.dep[al]) = M * u_al[al];
      for (int al = 0; al < n_dep; ++al)
        for (int be = 0; be < n_dep; ++be) {
          S q = S(0);
          for (int t = 0; t < metric.basis.n_terms; ++t) q += d2m[t][al][be] * vCv[t];
          const int i = metric.basis.dep[al];
          const int mm = metric.basis.dep[be];
          Q(i, mm) = S(2) * u_al[al].dot(P.col(mm)) - q;
        }
      for (int j = 2; j <= D; ++j)
        for (int l = 2; l <= D; ++l) {
          const S wpp = w_[k] * S(2) * dphi_[k][j] * dphi_[k][l];
          const S wpf = w_[k] * S(2) * dphi_[k][j] * phi_[k][l];
          const S wfp = w_[k] * S(2) * phi_[k][j] * dphi_[k][l];
          const S wff = w_[k] * phi_[k][j] * phi_[k][l];
          for (int i = 0; i < NX; ++i)
            for (int mm = 0; mm < NX; ++mm) {
              const int row = (j - 2) * NX + i;
              const int col = (l - 2) * NX + mm;
              const S gn_term = wpp * M(i, mm);
              hess[row * n + col] += gn_term - wpf * P(i, mm) - wfp * P(mm, i) + wff * Q(i, mm);
              if (gn) gn[row * n + col] += gn_term;
            }
        }
    }
    if (!group.all(pd)) return false;
    group.sum(&energy, 1);
    if (grad) group.sum(grad, n);
    if (kSecond) {
      group.sum(hess, n * n);
      if (gn) group.sum(gn, n * n);
    }
    if (speed_lo) {
      *speed_lo = group.min(lo);
      *speed_hi = group.max(hi);
    }
    // false for NaN inputs and for an E that overflowed: a W that is positive definite but nearly
    // singular at a node (e.g. W = x^4 C at |x| ~ 1e-81 is denormal) gives M = W^{-1} = inf there.
    return energy - energy == S(0);
  }

  int degree_ = 3;
  int n_nodes_ = 8;
  int max_iterations_ = 20;
  S tolerance_ = S(1e-12);
  bool fast_path_ = true;
  S s_[MaxNodes];
  S w_[MaxNodes];
  S phi_[MaxNodes][MaxDegree + 1];
  S dphi_[MaxNodes][MaxDegree + 1];
};

}  // namespace ccmkit::ccm
