#pragma once
// Polynomial dual contraction metric W(x) = sum_i W_i m_i(x) (docs/models.md sec. 2), evaluated
// allocation-free in host and device code.
//
//  - m_i(x) = prod_a x_{dep[a]}^{e_ia} are monomials of a chosen subset of the states (dep);
//  - W_i are symmetric NX x NX coefficient matrices; a constant metric is one monomial with
//    exponent 0;
//  - M(x) = W(x)^{-1}, dM/dx_j = -M (dW/dx_j) M;
//  - rho(x) = sum_i r_i n_i(x), an optional scalar polynomial used by the integral control law
//    (rho-form metric), with its own monomial basis.
// Units: raw state coordinates (no hidden scaling), see docs of the metric file format.
//
// All evaluators are templated on the argument scalar T so the same code runs with double, float
// and Ceres Jets; coefficients are stored in S. Capacities (MaxTerms, kMaxExponent) are
// compile-time, counts are run-time, nothing allocates.

#include "ccmkit/ccm/small_linalg.hpp"
#include "ccmkit/systems/config.hpp"

namespace ccmkit::ccm {

/// Largest exponent of a single variable in a monomial (the powers table size). Degree-4
/// polynomials are the published practice; 8 leaves room.
inline constexpr int kMaxExponent = 8;

/// A set of monomials in the states dep[0..n_dep-1] (0-based state indices, distinct).
/// exponent[i][a] is the power of x_{dep[a]} in monomial i.
template <int NX, int MaxTerms>
struct MonomialBasis {
  static_assert(NX >= 1 && MaxTerms >= 1, "MonomialBasis needs NX >= 1 and MaxTerms >= 1");
  int n_terms = 1;
  int n_dep = 0;
  int dep[NX] = {};
  int exponent[MaxTerms][NX] = {};

  /// True when there is exactly one monomial and it is the constant 1.
  CCMKIT_HD bool is_constant() const {
    if (n_terms != 1) return false;
    for (int a = 0; a < n_dep; ++a)
      if (exponent[0][a] != 0) return false;
    return true;
  }

  /// Powers table pw[a][p] = x_{dep[a]}^p, p = 0..kMaxExponent.
  template <class T>
  CCMKIT_HD void powers(const Vec<T, NX>& x, T pw[NX][kMaxExponent + 1]) const {
    for (int a = 0; a < n_dep; ++a) {
      const T xa = x(dep[a]);
      pw[a][0] = T(1);
      for (int p = 1; p <= kMaxExponent; ++p) pw[a][p] = pw[a][p - 1] * xa;
    }
  }

  /// m[i] = m_i(x).
  template <class T>
  CCMKIT_HD void values(const Vec<T, NX>& x, T m[MaxTerms]) const {
    T pw[NX][kMaxExponent + 1];
    powers(x, pw);
    for (int i = 0; i < n_terms; ++i) {
      T v = T(1);
      for (int a = 0; a < n_dep; ++a) v = v * pw[a][exponent[i][a]];
      m[i] = v;
    }
  }

  /// m[i] and dm[i][a] = d m_i / d x_{dep[a]} (slot index a, not the state index).
  template <class T>
  CCMKIT_HD void values_d1(const Vec<T, NX>& x, T m[MaxTerms], T dm[MaxTerms][NX]) const {
    T pw[NX][kMaxExponent + 1];
    powers(x, pw);
    for (int i = 0; i < n_terms; ++i) {
      T v = T(1);
      for (int a = 0; a < n_dep; ++a) v = v * pw[a][exponent[i][a]];
      m[i] = v;
      for (int a = 0; a < n_dep; ++a) {
        const int e = exponent[i][a];
        if (e == 0) {
          dm[i][a] = T(0);
          continue;
        }
        T d = T(e) * pw[a][e - 1];
        for (int b = 0; b < n_dep; ++b)
          if (b != a) d = d * pw[b][exponent[i][b]];
        dm[i][a] = d;
      }
    }
  }

  /// Adds d2m[i][a][b] = d^2 m_i / d x_{dep[a]} d x_{dep[b]} to values_d1 (symmetric in a, b).
  template <class T>
  CCMKIT_HD void values_d2(const Vec<T, NX>& x, T m[MaxTerms], T dm[MaxTerms][NX], T d2m[MaxTerms][NX][NX]) const {
    T pw[NX][kMaxExponent + 1];
    powers(x, pw);
    values_d1(x, m, dm);
    for (int i = 0; i < n_terms; ++i) {
      for (int a = 0; a < n_dep; ++a) {
        for (int b = a; b < n_dep; ++b) {
          T d;
          const int ea = exponent[i][a];
          if (a == b) {
            if (ea < 2) {
              d = T(0);
            } else {
              d = T(ea * (ea - 1)) * pw[a][ea - 2];
              for (int c = 0; c < n_dep; ++c)
                if (c != a) d = d * pw[c][exponent[i][c]];
            }
          } else {
            const int eb = exponent[i][b];
            if (ea == 0 || eb == 0) {
              d = T(0);
            } else {
              d = T(ea * eb) * pw[a][ea - 1] * pw[b][eb - 1];
              for (int c = 0; c < n_dep; ++c)
                if (c != a && c != b) d = d * pw[c][exponent[i][c]];
            }
          }
          d2m[i][a][b] = d;
          d2m[i][b][a] = d;
        }
      }
    }
  }
};

/// W, its derivatives, M = W^{-1} and its derivatives at one point. dW[j] and dM[j] are the
/// derivatives with respect to the STATE index j (zero for states the metric does not use).
template <class T, int NX>
struct MetricPoint {
  Mat<T, NX, NX> W;
  Mat<T, NX, NX> L;  // Cholesky factor W = L L^T
  Mat<T, NX, NX> M;
  Mat<T, NX, NX> dW[NX];
  Mat<T, NX, NX> dM[NX];
  bool positive_definite = false;  // false: W(x) not numerically PD; M, dM then undefined
};

/// The dual metric W(x) = sum_i W_i m_i(x), optional rho(x), and the certified data that come with
/// it (rate lambda, bounds, region). Trivially copyable; copy it into a kernel by value.
template <class S, int NX, int MaxTerms>
struct PolynomialDualMetric {
  using Scalar = S;
  static constexpr int kNX = NX;
  static constexpr int kMaxTerms = MaxTerms;
  using State = Vec<S, NX>;
  using Matrix = Mat<S, NX, NX>;

  MonomialBasis<NX, MaxTerms> basis;  // monomials of W
  Matrix coefficient[MaxTerms];       // W_i (symmetric)

  bool has_rho = false;
  MonomialBasis<NX, MaxTerms> rho_basis;  // monomials of rho
  S rho_coefficient[MaxTerms] = {};

  // Certified data (from the metric file). Defaults describe "no certificate".
  S lambda = S(0);  // contraction rate [1/s]: E(t) <= E(0) exp(-2 lambda t)
  S eps = S(0);     // margin used in C1
  S w_lower = S(0);  // w_lower I <= W(x) <= w_upper I on the region
  S w_upper = S(0);
  State region_lower = State::Constant(S(-1e30));  // box the certificate holds on
  State region_upper = State::Constant(S(1e30));

  /// A constant metric W(x) = W0 (region unbounded, bounds from the caller).
  static PolynomialDualMetric constant(const Matrix& W0, S rate) {
    PolynomialDualMetric m;
    m.basis.n_terms = 1;
    m.basis.n_dep = 0;
    m.coefficient[0] = W0;
    for (int i = 1; i < MaxTerms; ++i) m.coefficient[i].setZero();
    m.lambda = rate;
    return m;
  }

  CCMKIT_HD bool is_constant() const { return basis.is_constant(); }

  CCMKIT_HD bool in_region(const State& x) const {
    for (int i = 0; i < NX; ++i)
      if (!(x(i) >= region_lower(i) && x(i) <= region_upper(i))) return false;
    return true;
  }

  template <class T>
  CCMKIT_HD Mat<T, NX, NX> W(const Vec<T, NX>& x) const {
    // Zero-initialised monomial arrays here and below: the basis writes only the first n_terms
    // entries, a run-time count that gcc's -Wmaybe-uninitialized cannot follow.
    T m[MaxTerms] = {};
    basis.values(x, m);
    Mat<T, NX, NX> w = Mat<T, NX, NX>::Zero();
    for (int i = 0; i < basis.n_terms; ++i) w += coefficient[i].template cast<T>() * m[i];
    return w;
  }

  /// W and dW/dx_j for every state j.
  template <class T>
  CCMKIT_HD void W_and_gradient(const Vec<T, NX>& x, Mat<T, NX, NX>& w, Mat<T, NX, NX> dw[NX]) const {
    T m[MaxTerms] = {};
    T dm[MaxTerms][NX];
    basis.values_d1(x, m, dm);
    w.setZero();
    for (int j = 0; j < NX; ++j) dw[j].setZero();
    for (int i = 0; i < basis.n_terms; ++i) {
      const Mat<T, NX, NX> c = coefficient[i].template cast<T>();
      w += c * m[i];
      for (int a = 0; a < basis.n_dep; ++a) dw[basis.dep[a]] += c * dm[i][a];
    }
  }

  /// Everything at once: W, L, M, dW, dM. Returns positive_definite in the result.
  template <class T>
  CCMKIT_HD void evaluate(const Vec<T, NX>& x, MetricPoint<T, NX>& p) const {
    W_and_gradient(x, p.W, p.dW);
    p.positive_definite = cholesky(p.W, p.L);
    if (!p.positive_definite) return;
    p.M = cholesky_inverse(p.L);
    for (int j = 0; j < NX; ++j) p.dM[j] = -(p.M * p.dW[j] * p.M);
  }

  /// M(x) = W(x)^{-1}; returns false when W(x) is not positive definite.
  template <class T>
  CCMKIT_HD bool M(const Vec<T, NX>& x, Mat<T, NX, NX>& m_out) const {
    Mat<T, NX, NX> L;
    if (!cholesky(W(x), L)) return false;
    m_out = cholesky_inverse(L);
    return true;
  }

  /// rho(x); zero when the metric has no rho.
  template <class T>
  CCMKIT_HD T rho(const Vec<T, NX>& x) const {
    if (!has_rho) return T(0);
    T m[MaxTerms] = {};
    rho_basis.values(x, m);
    T r = T(0);
    for (int i = 0; i < rho_basis.n_terms; ++i) r += T(rho_coefficient[i]) * m[i];
    return r;
  }
};

}  // namespace ccmkit::ccm
