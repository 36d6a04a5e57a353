#pragma once
// Common macros and the Eigen include used by every ccmkit header that may be compiled by nvcc.

#if defined(__CUDACC__)
#define CCMKIT_HD __host__ __device__
#define CCMKIT_DEVICE_COMPILE 1
#else
#define CCMKIT_HD
#endif

// Eigen 3.4.0 marks its defaulted DenseStorage copy/move members __host__ __device__, which
// nvcc >= 12 reports as warning 20012 ("annotation is ignored on a function explicitly defaulted").
// The warning is about Eigen's own header, is harmless, and cannot be fixed from outside Eigen,
// so it is silenced for the duration of this one include only; it stays enabled for our code.
#if defined(__CUDACC__)
#pragma nv_diagnostic push
#pragma nv_diag_suppress 20012
#endif
#include <Eigen/Core>
#if defined(__CUDACC__)
#pragma nv_diagnostic pop
#endif

namespace ccmkit {

// Fixed-size Eigen types; Eigen's default options already make 1 x N row vectors row-major.
template <class S, int R, int C>
using Mat = Eigen::Matrix<S, R, C>;
template <class S, int N>
using Vec = Eigen::Matrix<S, N, 1>;

/// All coefficients finite, usable in device code (Eigen's allFinite() is host-only). x - x is NaN
/// exactly when x is NaN or +-Inf (valid without -ffast-math, which ccmkit never uses).
template <class Derived>
CCMKIT_HD inline bool all_finite(const Eigen::MatrixBase<Derived>& m) {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      const auto d = m.coeff(i, j) - m.coeff(i, j);
      if (!(d == d)) return false;
    }
  return true;
}

}  // namespace ccmkit
