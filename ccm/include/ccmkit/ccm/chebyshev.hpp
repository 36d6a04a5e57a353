#pragma once
// Chebyshev tools on s in [0, 1] for the pseudospectral geodesic (Leung & Manchester, ACC 2017).
//
// Conventions: t = 2 s - 1 maps [0, 1] to [-1, 1]; T_j is the Chebyshev polynomial of the first
// kind, so a coordinate of gamma is sum_j c_j T_j(2 s - 1) and d/ds = 2 d/dt.
// Chebyshev-Gauss-Lobatto nodes with n_nodes = N + 1 points: s_k = (1 - cos(pi k / N)) / 2,
// k = 0..N, so s_0 = 0 and s_N = 1 (ascending). Clenshaw-Curtis weights w_k on [0, 1] sum to 1 and
// integrate polynomials of degree <= N exactly (degree N + 1 as well when N is even).

#include <cmath>

#include "ccmkit/systems/config.hpp"

namespace ccmkit::ccm {

/// T_0(t) .. T_degree(t) into Tv[0..degree].
template <class T>
CCMKIT_HD inline void chebyshev_values(T t, int degree, T* Tv) {
  Tv[0] = T(1);
  if (degree >= 1) Tv[1] = t;
  for (int j = 2; j <= degree; ++j) Tv[j] = T(2) * t * Tv[j - 1] - Tv[j - 2];
}

/// T_j(t) and dT_j/dt for j = 0..degree. Uses T'_j = j U_{j-1} with U the second-kind polynomials
/// (U_0 = 1, U_1 = 2t, U_j = 2t U_{j-1} - U_{j-2}), which is exact at t = +-1 too.
template <class T>
CCMKIT_HD inline void chebyshev_values_and_derivatives(T t, int degree, T* Tv, T* dTv) {
  chebyshev_values(t, degree, Tv);
  dTv[0] = T(0);
  T u_prev = T(1);  // U_{j-1}
  T u_prev2 = T(0); // U_{j-2}
  for (int j = 1; j <= degree; ++j) {
    dTv[j] = T(j) * u_prev;
    const T u_next = T(2) * t * u_prev - u_prev2;  // U_j (U_1 = 2t since U_{-1} = 0)
    u_prev2 = u_prev;
    u_prev = u_next;
  }
}

/// Chebyshev-Gauss-Lobatto nodes on [0, 1], ascending (s[0] = 0, s[n_nodes-1] = 1); n_nodes >= 2.
template <class T>
CCMKIT_HD inline void cgl_nodes_unit(int n_nodes, T* s) {
  const int N = n_nodes - 1;
  const double pi = 3.14159265358979323846;
  for (int k = 0; k <= N; ++k) s[k] = T(0.5 * (1.0 - std::cos(pi * double(k) / double(N))));
  s[0] = T(0);
  s[N] = T(1);
  if (N % 2 == 0) s[N / 2] = T(0.5);
}

/// Clenshaw-Curtis weights for the nodes of cgl_nodes_unit, scaled to [0, 1] (sum = 1):
/// on [-1, 1], w_k = (c_k / N) (1 - sum_{j=1}^{floor(N/2)} b_j cos(2 j k pi / N) / (4 j^2 - 1)),
/// c_0 = c_N = 1, c_k = 2 otherwise, b_j = 1 for j = N/2 and 2 otherwise. Computed in double.
template <class T>
CCMKIT_HD inline void clenshaw_curtis_weights_unit(int n_nodes, T* w) {
  const int N = n_nodes - 1;
  const double pi = 3.14159265358979323846;
  for (int k = 0; k <= N; ++k) {
    double sum = 0;
    for (int j = 1; j <= N / 2; ++j) {
      const double b = (2 * j == N) ? 1.0 : 2.0;
      sum += b * std::cos(2.0 * pi * double(j) * double(k) / double(N)) / (4.0 * double(j) * double(j) - 1.0);
    }
    const double c = (k == 0 || k == N) ? 1.0 : 2.0;
    w[k] = T(0.5 * c / double(N) * (1.0 - sum));
  }
}

}  // namespace ccmkit::ccm
