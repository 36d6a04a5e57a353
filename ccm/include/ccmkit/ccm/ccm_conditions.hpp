#pragma once
// The CCM conditions at one point (docs/models.md sec. 2), shared by the online tests and the offline
// dense certifier so there is ONE implementation of C1.
//
// With A = df/dx and d_f W = sum_j (dW/dx_j) f_j:
//   contraction matrix  C(x)   = -d_f W + A W + W A^T + 2 lambda W              (NX x NX)
//   C1 (strong CCM)     B_perp^T C(x) B_perp <= -eps I                           (NX-NU square)
//   rho form            C(x) - rho(x) B B^T <= 0   (needed by the integral law)
//   bounds              w_lower I <= W(x) <= w_upper I.
// The matrix builders are CCMKIT_HD; the eigenvalue wrappers at the bottom are host-only (Eigen's
// SelfAdjointEigenSolver) and are what the certifier calls.
// The Killing condition C2: for every column b_j of B,
//   K_j(x) = B_perp^T (d_{b_j} W - (db_j/dx) W - W (db_j/dx)^T) B_perp = 0,
// with db_j/dx = d(B(x) e_j)/dx (the system's dBu_dx at u = e_j; zero when B is constant). It holds
// by structure when B is constant and W does not depend on the actuated states; killing_violation()
// measures it for constant and state-dependent B (StateInputSystem: B_perp(x)).

#include <Eigen/Eigenvalues>
#include <algorithm>

#include "ccmkit/ccm/metric.hpp"
#include "ccmkit/systems/system.hpp"

namespace ccmkit::ccm {

/// C(x) = -d_f W + A W + W A^T + 2 lambda W (before projection with B_perp).
template <ControlAffineSystem Sys, class S, int MaxTerms>
CCMKIT_HD inline typename Sys::StateMatrix contraction_matrix(const Sys& sys,
                                                              const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric,
                                                              const typename Sys::State& x, S lambda) {
  constexpr int NX = Sys::kNX;
  Mat<S, NX, NX> W;
  Mat<S, NX, NX> dW[NX];
  metric.W_and_gradient(x, W, dW);
  const typename Sys::State fx = sys.f(x);
  Mat<S, NX, NX> dfW = Mat<S, NX, NX>::Zero();
  for (int j = 0; j < NX; ++j) dfW += dW[j] * fx(j);
  const typename Sys::StateMatrix A = sys.A(x);
  typename Sys::StateMatrix C = -dfW + A * W + W * A.transpose() + S(2) * lambda * W;
  return S(0.5) * (C + C.transpose());  // exact symmetry for the eigenvalue solvers
}

/// B_perp^T C(x) B_perp with an explicit annihilator (any system).
template <ControlAffineSystem Sys, class S, int MaxTerms, int NP>
CCMKIT_HD inline Mat<S, NP, NP> c1_matrix(const Sys& sys, const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric,
                                          const typename Sys::State& x, S lambda, const Mat<S, Sys::kNX, NP>& B_perp) {
  const typename Sys::StateMatrix C = contraction_matrix(sys, metric, x, lambda);
  return B_perp.transpose() * C * B_perp;
}

/// B_perp^T C(x) B_perp with the system's own annihilator (B_perp(), or B_perp(x) for a state-dependent B).
template <AnnihilatedSystem Sys, class S, int MaxTerms>
CCMKIT_HD inline Mat<S, Sys::kNX - Sys::kNU, Sys::kNX - Sys::kNU> c1_matrix(
    const Sys& sys, const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric, const typename Sys::State& x, S lambda) {
  return c1_matrix(sys, metric, x, lambda, annihilator_at(sys, x));
}

/// C(x) - rho(x) B(x) B(x)^T (rho-form condition: must be negative semidefinite).
template <ControlAffineSystem Sys, class S, int MaxTerms>
CCMKIT_HD inline typename Sys::StateMatrix rho_form_matrix(const Sys& sys,
                                                           const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric,
                                                           const typename Sys::State& x, S lambda) {
  const typename Sys::InputMatrix B = sys.B(x);
  typename Sys::StateMatrix R = contraction_matrix(sys, metric, x, lambda) - metric.rho(x) * (B * B.transpose());
  return S(0.5) * (R + R.transpose());
}

/// Killing condition C2: max over columns b_j of the largest |entry| of
/// K_j = B_perp^T (d_{b_j} W - (db_j/dx) W - W (db_j/dx)^T) B_perp (db_j/dx = 0 for constant B).
/// Zero when B is constant and W does not depend on actuated states.
template <AnnihilatedSystem Sys, class S, int MaxTerms>
CCMKIT_HD inline S killing_violation(const Sys& sys, const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric,
                                     const typename Sys::State& x) {
  constexpr int NX = Sys::kNX;
  Mat<S, NX, NX> W;
  Mat<S, NX, NX> dW[NX];
  metric.W_and_gradient(x, W, dW);
  const typename Sys::InputMatrix B = sys.B(x);
  const auto Bp = annihilator_at(sys, x);
  S worst = S(0);
  for (int c = 0; c < Sys::kNU; ++c) {
    Mat<S, NX, NX> dbW = Mat<S, NX, NX>::Zero();
    for (int j = 0; j < NX; ++j) dbW += dW[j] * B(j, c);
    if constexpr (!Sys::kConstantInputMatrix) {
      typename Sys::Control e = Sys::Control::Zero();
      e(c) = S(1);
      const typename Sys::StateMatrix D = sys.dBu_dx(x, e);  // d b_c / dx
      dbW -= D * W + W * D.transpose();
    }
    const auto K = (Bp.transpose() * dbW * Bp).eval();
    for (int i = 0; i < K.rows(); ++i)
      for (int j = 0; j < K.cols(); ++j) {
        const S a = K(i, j) < S(0) ? -K(i, j) : K(i, j);
        if (a > worst) worst = a;
      }
  }
  return worst;
}

// ---- Host-side wrappers (eigenvalues) ---------------------------------------------------------

/// Everything the dense certifier needs at one point. margin >= 0 means the point passes:
/// margin = min(-eps - c1_max_eig, w_min - w_lower, w_upper - w_max).
struct CcmPointCheck {
  double c1_max_eig = 0;   // largest eigenvalue of B_perp^T C B_perp (must be <= -eps)
  double rho_max_eig = 0;  // largest eigenvalue of the rho-form matrix (<= 0), 0 when no rho
  double w_min_eig = 0;    // smallest / largest eigenvalue of W(x)
  double w_max_eig = 0;
  double margin = 0;
};

template <class Derived>
inline double max_symmetric_eigenvalue(const Eigen::MatrixBase<Derived>& A) {
  Eigen::MatrixXd a = A.template cast<double>();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(a, Eigen::EigenvaluesOnly);
  return es.eigenvalues().maxCoeff();
}
template <class Derived>
inline double min_symmetric_eigenvalue(const Eigen::MatrixBase<Derived>& A) {
  Eigen::MatrixXd a = A.template cast<double>();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(a, Eigen::EigenvaluesOnly);
  return es.eigenvalues().minCoeff();
}

/// Checks C1 (with B_perp given), the W bounds and (when the metric has rho) the rho form at x,
/// using the metric's lambda / eps / w_lower / w_upper unless overridden.
template <ControlAffineSystem Sys, class S, int MaxTerms, int NP>
inline CcmPointCheck check_ccm_at(const Sys& sys, const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric,
                                  const typename Sys::State& x, const Mat<S, Sys::kNX, NP>& B_perp) {
  CcmPointCheck r;
  r.c1_max_eig = max_symmetric_eigenvalue(c1_matrix(sys, metric, x, metric.lambda, B_perp));
  const auto W = metric.W(x);
  Eigen::MatrixXd w = W.template cast<double>();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(w, Eigen::EigenvaluesOnly);
  r.w_min_eig = es.eigenvalues().minCoeff();
  r.w_max_eig = es.eigenvalues().maxCoeff();
  r.margin = std::min({-double(metric.eps) - r.c1_max_eig, r.w_min_eig - double(metric.w_lower),
                       double(metric.w_upper) - r.w_max_eig});
  if (metric.has_rho) {
    r.rho_max_eig = max_symmetric_eigenvalue(rho_form_matrix(sys, metric, x, metric.lambda));
    r.margin = std::min(r.margin, -r.rho_max_eig);
  }
  return r;
}

template <AnnihilatedSystem Sys, class S, int MaxTerms>
inline CcmPointCheck check_ccm_at(const Sys& sys, const PolynomialDualMetric<S, Sys::kNX, MaxTerms>& metric,
                                  const typename Sys::State& x) {
  return check_ccm_at(sys, metric, x, annihilator_at(sys, x));
}

}  // namespace ccmkit::ccm
