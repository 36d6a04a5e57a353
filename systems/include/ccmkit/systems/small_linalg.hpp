#pragma once
// Small dense linear algebra for fixed-size matrices that must also run in device code.
//
// Eigen's decompositions (LLT, LU, ...) are not usable inside CUDA kernels, so the few
// factorisations the device code needs (CCM geodesics, tracking gains, noise covariances) are
// written out here, once, for every module. They are templated on the scalar so the
// same code evaluates doubles, floats and Ceres Jets (the comparisons only look at the value).
// Conventions: A = L L^T with L lower triangular; every routine reads only the lower triangle of
// the symmetric input; "solve" routines work in place on the right-hand side.

#include <cmath>

#include "ccmkit/systems/config.hpp"

namespace ccmkit::linalg {

/// True when every entry is finite (x - x is 0 for finite x, NaN for inf and NaN). Device-safe,
/// unlike Eigen's allFinite().
template <class Derived>
CCMKIT_HD inline bool all_finite(const Eigen::MatrixBase<Derived>& v) {
  for (int i = 0; i < v.rows(); ++i)
    for (int j = 0; j < v.cols(); ++j) {
      const auto d = v(i, j) - v(i, j);
      if (!(d == d)) return false;
    }
  return true;
}

/// Cholesky factor A = L L^T of a symmetric matrix (lower triangle read). Returns false (and
/// leaves L partially filled) when a pivot is not strictly positive or is NaN, i.e. A is not
/// numerically positive definite.
template <class T, int N>
CCMKIT_HD inline bool cholesky(const Mat<T, N, N>& A, Mat<T, N, N>& L) {
  using std::sqrt;
  for (int j = 0; j < N; ++j) {
    T d = A(j, j);
    for (int k = 0; k < j; ++k) d -= L(j, k) * L(j, k);
    if (!(d > T(0))) return false;  // also catches NaN
    const T ljj = sqrt(d);
    L(j, j) = ljj;
    for (int i = j + 1; i < N; ++i) {
      T s = A(i, j);
      for (int k = 0; k < j; ++k) s -= L(i, k) * L(j, k);
      L(i, j) = s / ljj;
    }
    for (int i = 0; i < j; ++i) L(i, j) = T(0);
  }
  return true;
}

/// y <- L^{-1} y (forward substitution).
template <class T, int N>
CCMKIT_HD inline void solve_lower_in_place(const Mat<T, N, N>& L, Vec<T, N>& y) {
  for (int i = 0; i < N; ++i) {
    T s = y(i);
    for (int k = 0; k < i; ++k) s -= L(i, k) * y(k);
    y(i) = s / L(i, i);
  }
}

/// y <- L^{-T} y (back substitution with the transpose).
template <class T, int N>
CCMKIT_HD inline void solve_lower_transposed_in_place(const Mat<T, N, N>& L, Vec<T, N>& y) {
  for (int i = N - 1; i >= 0; --i) {
    T s = y(i);
    for (int k = i + 1; k < N; ++k) s -= L(k, i) * y(k);
    y(i) = s / L(i, i);
  }
}

/// Returns A^{-1} b given the Cholesky factor L of A.
template <class T, int N>
CCMKIT_HD inline Vec<T, N> cholesky_solve(const Mat<T, N, N>& L, const Vec<T, N>& b) {
  Vec<T, N> y = b;
  solve_lower_in_place(L, y);
  solve_lower_transposed_in_place(L, y);
  return y;
}

/// Returns A^{-1} (symmetric) given the Cholesky factor L of A.
template <class T, int N>
CCMKIT_HD inline Mat<T, N, N> cholesky_inverse(const Mat<T, N, N>& L) {
  Mat<T, N, N> inv;
  for (int j = 0; j < N; ++j) {
    Vec<T, N> e = Vec<T, N>::Zero();
    e(j) = T(1);
    inv.col(j) = cholesky_solve(L, e);
  }
  // Symmetrise: the two triangles agree up to rounding; make them agree exactly.
  for (int i = 0; i < N; ++i)
    for (int j = i + 1; j < N; ++j) {
      const T m = T(0.5) * (inv(i, j) + inv(j, i));
      inv(i, j) = m;
      inv(j, i) = m;
    }
  return inv;
}

/// Dynamic-capacity variants on raw row-major arrays (n <= capacity known at compile time by the
/// caller). Used by the geodesic solver whose unknown count is a run-time setting.
/// a: n x n symmetric (lower triangle read), overwritten by L (lower triangle, row-major).
template <class T>
CCMKIT_HD inline bool cholesky_in_place(T* a, int n) {
  using std::sqrt;
  for (int j = 0; j < n; ++j) {
    T d = a[j * n + j];
    for (int k = 0; k < j; ++k) d -= a[j * n + k] * a[j * n + k];
    if (!(d > T(0))) return false;
    const T ljj = sqrt(d);
    a[j * n + j] = ljj;
    for (int i = j + 1; i < n; ++i) {
      T s = a[i * n + j];
      for (int k = 0; k < j; ++k) s -= a[i * n + k] * a[j * n + k];
      a[i * n + j] = s / ljj;
    }
  }
  return true;
}

/// b <- (L L^T)^{-1} b for the factor produced by cholesky_in_place.
template <class T>
CCMKIT_HD inline void cholesky_solve_in_place(const T* l, int n, T* b) {
  for (int i = 0; i < n; ++i) {
    T s = b[i];
    for (int k = 0; k < i; ++k) s -= l[i * n + k] * b[k];
    b[i] = s / l[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    T s = b[i];
    for (int k = i + 1; k < n; ++k) s -= l[k * n + i] * b[k];
    b[i] = s / l[i * n + i];
  }
}

}  // namespace ccmkit::linalg
