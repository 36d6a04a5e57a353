// Chebyshev nodes, Clenshaw-Curtis weights and basis derivatives against closed forms.

#include <catch2/catch.hpp>
#include <cmath>

#include "ccmkit/ccm/chebyshev.hpp"

using namespace ccmkit::ccm;

TEST_CASE("Clenshaw-Curtis weights sum to 1 and integrate polynomials up to the node degree exactly", "[ccm][chebyshev]") {
  for (int n_nodes = 2; n_nodes <= 16; ++n_nodes) {
    double s[16], w[16];
    cgl_nodes_unit(n_nodes, s);
    clenshaw_curtis_weights_unit(n_nodes, w);
    REQUIRE(s[0] == 0.0);
    REQUIRE(s[n_nodes - 1] == 1.0);
    double sum = 0;
    for (int k = 0; k < n_nodes; ++k) {
      sum += w[k];
      REQUIRE(w[k] > 0.0);
      if (k > 0) REQUIRE(s[k] > s[k - 1]);
    }
    REQUIRE(sum == Approx(1.0).epsilon(1e-14));
    const int N = n_nodes - 1;
    const int exact_degree = (N % 2 == 0) ? N + 1 : N;
    for (int p = 0; p <= exact_degree + 1; ++p) {
      double q = 0;
      for (int k = 0; k < n_nodes; ++k) q += w[k] * std::pow(s[k], p);
      const double truth = 1.0 / (p + 1);
      if (p <= exact_degree)
        REQUIRE(q == Approx(truth).epsilon(1e-13));
      else if (n_nodes > 2 && n_nodes <= 10)
        REQUIRE(std::abs(q - truth) > 1e-12);  // and not beyond: the test can tell exactness apart
    }
  }
}

TEST_CASE("Chebyshev values and derivatives are exact", "[ccm][chebyshev]") {
  const int D = 9;
  double Tv[D + 1], dTv[D + 1];
  for (double t : {-1.0, -0.73, -0.2, 0.0, 0.31, 0.9, 1.0}) {
    chebyshev_values_and_derivatives(t, D, Tv, dTv);
    const double th = std::acos(t);
    for (int j = 0; j <= D; ++j) {
      REQUIRE(Tv[j] == Approx(std::cos(j * th)).margin(1e-13));
      double d;
      if (t == 1.0)
        d = j * j;
      else if (t == -1.0)
        d = ((j + 1) % 2 == 0 ? 1.0 : -1.0) * j * j;
      else
        d = j * std::sin(j * th) / std::sin(th);
      REQUIRE(dTv[j] == Approx(d).margin(1e-11));
    }
    // A polynomial given in monomials, converted by hand: p(t) = 4t^3 - 3t + 2 (2 t^2 - 1) = T_3 + 2 T_2.
    const double p_prime = 12 * t * t - 3 + 8 * t;
    REQUIRE(dTv[3] + 2 * dTv[2] == Approx(p_prime).margin(1e-12));
  }
}
