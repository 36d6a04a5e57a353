// The NLP's exact derivatives against finite differences, and its dimensions.
#include <catch2/catch.hpp>
#include <random>

#include "ccm_nlp.hpp"
#include "ccmkit/offline/polynomial_basis.hpp"

using namespace ccmkit::offline;
using namespace ccmkit::offline::detail;

namespace {
NlpData random_nlp(std::mt19937_64& rng, int nx, int m, int n_mono, int n_rho, int n_c1, int n_b) {
  std::normal_distribution<double> N(0.0, 1.0);
  NlpData d;
  d.nx = nx;
  d.m = m;
  d.n_monomials = n_mono;
  d.n_coef = n_mono * tri_size(nx);
  d.n_rho = n_rho;
  d.eps = 0.03;
  d.regularization = 0.01;
  for (int k = 0; k < n_c1; ++k) {
    Eigen::MatrixXd G(tri_size(m), d.n_coef + n_rho);
    for (Eigen::Index i = 0; i < G.size(); ++i) G(i) = (i % 3 == 0) ? 0.0 : N(rng);  // structural zeros too
    d.cond_maps.push_back(G);
  }
  for (int j = 0; j < n_b; ++j) {
    Eigen::VectorXd mono(n_mono);
    for (int i = 0; i < n_mono; ++i) mono(i) = (i == 1 && j == 0) ? 0.0 : N(rng);
    d.bound_monomials.push_back(mono);
  }
  d.initial_coefficients = Eigen::VectorXd::Zero(d.n_coef + n_rho);
  return d;
}
}  // namespace

TEST_CASE("CCM NLP: analytic Jacobian and Hessian match finite differences", "[offline][nlp]") {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> N(0.0, 1.0);
  for (int rho : {0, 2}) {
    const NlpData d = random_nlp(rng, 3, rho ? 3 : 2, 4, rho, 3, 2);
    const auto [n, m] = nlp_dimensions(d);
    // n = coefficients + w_upper + rho + slacks; m = packed entries of every slack block.
    CHECK(n == 4 * 6 + 1 + rho + 3 * tri_size(d.m) + 2 * 2 * 6);
    CHECK(m == 3 * tri_size(d.m) + 2 * 2 * 6);
    Eigen::VectorXd z(n), y(m);
    for (int i = 0; i < n; ++i) z(i) = N(rng);
    for (int i = 0; i < m; ++i) y(i) = N(rng);
    const auto [ej, eh] = nlp_derivative_errors(d, z, y, 0.7);
    CHECK(ej < 1e-7);
    CHECK(eh < 1e-7);
  }
}

TEST_CASE("MonomialBasis: ordering, gradients and bad input", "[offline][nlp]") {
  const MonomialBasis b(3, {0, 1}, 2, {2.0, 4.0});
  REQUIRE(b.size() == 6);
  CHECK(b.exponents()[0] == std::vector<int>{0, 0});
  Eigen::VectorXd x(3);
  x << 1.0, -2.0, 5.0;
  Eigen::VectorXd m;
  Eigen::MatrixXd g;
  b.values_and_gradients(x, m, g);
  const double h = 1e-6;
  for (int j = 0; j < 3; ++j) {
    Eigen::VectorXd xp = x, xm = x, mp, mm;
    xp(j) += h;
    xm(j) -= h;
    b.values(xp, mp);
    b.values(xm, mm);
    CHECK(((mp - mm) / (2 * h) - g.col(j)).cwiseAbs().maxCoeff() < 1e-8);
  }
  CHECK_THROWS_AS(MonomialBasis(3, {0, 3}, 2), std::invalid_argument);
  CHECK_THROWS_AS(MonomialBasis(3, {0, 0}, 2), std::invalid_argument);
  CHECK_THROWS_AS(MonomialBasis(3, {0}, 13), std::invalid_argument);
}
