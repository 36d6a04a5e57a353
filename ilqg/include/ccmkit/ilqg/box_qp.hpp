#pragma once
// Small box-constrained QP for the control update of iLQG with control limits (Tassa, Mansard and
// Todorov, "Control-limited differential dynamic programming", ICRA 2014):
//   minimise 1/2 d^T H d + g^T d   subject to   lower <= d <= upper,
// solved by projected Newton with an Armijo search along the projected arc. Fixed size, no heap.
//
// The free-subspace solve uses H with the clamped rows and columns replaced by the identity, so one
// fixed-size Cholesky solves exactly the free block (the clamped block decouples).

#include <Eigen/Cholesky>

#include "ccmkit/systems/config.hpp"

namespace ccmkit::ilqg {

template <class S, int N>
struct BoxQpResult {
  Vec<S, N> d = Vec<S, N>::Zero();
  Eigen::Matrix<bool, N, 1> clamped = Eigen::Matrix<bool, N, 1>::Constant(false);
  Eigen::LLT<Mat<S, N, N>> free_factor;  // factor of H with clamped rows/cols set to the identity
  bool ok = false;                       // false when the free block is not positive definite
  int iterations = 0;
};

/// Hessian H restricted to the free set: clamped rows and columns replaced by the identity.
template <class S, int N>
Mat<S, N, N> restrict_to_free(const Mat<S, N, N>& H, const Eigen::Matrix<bool, N, 1>& clamped) {
  Mat<S, N, N> Hf = H;
  for (int i = 0; i < N; ++i) {
    if (!clamped(i)) continue;
    Hf.row(i).setZero();
    Hf.col(i).setZero();
    Hf(i, i) = S(1);
  }
  return Hf;
}

template <class S, int N>
BoxQpResult<S, N> solve_box_qp(const Mat<S, N, N>& H, const Vec<S, N>& g, const Vec<S, N>& lower,
                               const Vec<S, N>& upper, const Vec<S, N>& d0, int max_iterations = 50) {
  BoxQpResult<S, N> r;
  const auto value = [&](const Vec<S, N>& d) { return S(0.5) * d.dot(H * d) + g.dot(d); };
  Vec<S, N> d = d0.cwiseMax(lower).cwiseMin(upper);
  S f = value(d);
  for (r.iterations = 0; r.iterations < max_iterations; ++r.iterations) {
    const Vec<S, N> grad = g + H * d;
    Eigen::Matrix<bool, N, 1> clamped;
    bool all_clamped = true;
    for (int i = 0; i < N; ++i) {
      clamped(i) = (d(i) <= lower(i) && grad(i) > S(0)) || (d(i) >= upper(i) && grad(i) < S(0));
      all_clamped = all_clamped && clamped(i);
    }
    r.clamped = clamped;
    r.free_factor.compute(restrict_to_free(H, clamped));
    if (r.free_factor.info() != Eigen::Success) {
      r.ok = false;
      r.d = d;
      return r;
    }
    if (all_clamped) break;
    // Newton step on the free set with the clamped coordinates held.
    Vec<S, N> grad_free = grad;
    for (int i = 0; i < N; ++i)
      if (clamped(i)) grad_free(i) = S(0);
    if (grad_free.norm() < S(1e-12) * (S(1) + g.norm())) break;
    const Vec<S, N> step = -r.free_factor.solve(grad_free);
    // Armijo search along the projected arc.
    S alpha = S(1);
    bool moved = false;
    while (alpha > S(1e-10)) {
      const Vec<S, N> trial = (d + alpha * step).cwiseMax(lower).cwiseMin(upper);
      const S ft = value(trial);
      if (ft <= f + S(0.1) * grad.dot(trial - d)) {
        moved = (trial - d).norm() > S(0);
        d = trial;
        f = ft;
        break;
      }
      alpha *= S(0.5);
    }
    if (!moved) break;
  }
  r.d = d;
  r.ok = true;
  return r;
}

}  // namespace ccmkit::ilqg
