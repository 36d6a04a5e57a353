// Built-in geodesic solver: straight line for constant metrics, optimality for non-flat ones,
// analytic gradient/Hessian against finite differences, warm starts, float.

#include <catch2/catch.hpp>
#include <random>

#include "ccmkit/ccm/geodesic.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "metric_fixtures.hpp"
#include "test_utils.hpp"

using namespace ccmkit;

namespace {
template <class S, int NX, int MaxTerms, int MaxD, int MaxN>
S straight_line_energy(const ccm::PolynomialDualMetric<S, NX, MaxTerms>& m,
                       const ccm::GeodesicSolver<S, NX, MaxD, MaxN>& solver, const Vec<S, NX>& x0,
                       const Vec<S, NX>& x1) {
  S a[ccm::GeodesicSolver<S, NX, MaxD, MaxN>::kMaxUnknowns] = {};
  S e = S(0);
  REQUIRE(solver.energy_and_gradient(m, x0, x1, a, e, nullptr));
  return e;
}
const Eigen::Vector3d kLo = Eigen::Vector3d::Constant(-2.0);
const Eigen::Vector3d kHi = Eigen::Vector3d::Constant(2.0);
}  // namespace

TEST_CASE("constant metric: straight line and E = dx^T M dx", "[ccm][geodesic]") {
  const auto metric = ccm::published_double_integrator_metric(0.8);
  const Eigen::Matrix4d W = metric.coefficient[0];
  const Eigen::Matrix4d M = W.inverse();
  for (bool fast : {true, false}) {
    ccm::GeodesicSettings st;
    st.degree = 4;
    st.nodes = 9;
    st.constant_metric_fast_path = fast;
    const ccm::GeodesicSolver<double, 4, 5, 12> solver(st);
    std::mt19937_64 rng(7);
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::Vector4d x0 = test::uniform_in_box(rng, Eigen::Vector4d(Eigen::Vector4d::Constant(-3)), Eigen::Vector4d(Eigen::Vector4d::Constant(3)));
      const Eigen::Vector4d x1 = test::uniform_in_box(rng, Eigen::Vector4d(Eigen::Vector4d::Constant(-3)), Eigen::Vector4d(Eigen::Vector4d::Constant(3)));
      ccm::GeodesicResult<double, 4, 5> r;
      solver.solve(metric, x0, x1, nullptr, r);
      const Eigen::Vector4d dx = x1 - x0;
      REQUIRE(r.converged);
      REQUIRE(r.energy == Approx(dx.dot(M * dx)).epsilon(1e-13));
      REQUIRE(r.validity < 1e-12);
      if (fast) REQUIRE(r.iterations == 0);
      for (double s : {0.0, 0.25, 0.5, 0.9, 1.0}) {
        Eigen::Vector4d g, gs;
        r.evaluate(s, g, gs);
        REQUIRE((g - (x0 + s * dx)).norm() < 1e-12 * (1 + dx.norm()));
        REQUIRE((gs - dx).norm() < 1e-12 * (1 + dx.norm()));
      }
    }
  }
}

TEST_CASE("energy gradient and Hessian match finite differences", "[ccm][geodesic]") {
  ccm::GeodesicSettings st;
  st.degree = 4;
  st.nodes = 9;
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(st);
  const auto quad = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const auto flat1 = test::one_plus_x0_squared_metric<double, 3, 8>();
  std::mt19937_64 rng(8);
  const int n = solver.unknowns();
  REQUIRE(n == 9);
  for (const auto* m : {&quad, &flat1}) {
    for (int trial = 0; trial < 5; ++trial) {
      const Eigen::Vector3d x0 = 0.5 * test::uniform_in_box(rng, kLo, kHi);
      const Eigen::Vector3d x1 = 0.5 * test::uniform_in_box(rng, kLo, kHi);
      Eigen::VectorXd a = 0.2 * Eigen::VectorXd::Random(n);
      double e, g[15], H[225];
      REQUIRE(solver.energy_gradient_hessian(*m, x0, x1, a.data(), e, g, H));
      double e2, g2[15];
      REQUIRE(solver.energy_and_gradient(*m, x0, x1, a.data(), e2, g2));
      REQUIRE(e2 == Approx(e).epsilon(1e-14));
      auto energy = [&](const Eigen::VectorXd& y) {
        double ee = 0;
        solver.energy_and_gradient(*m, x0, x1, y.data(), ee, nullptr);
        return Eigen::Matrix<double, 1, 1>(ee);
      };
      auto gradient = [&](const Eigen::VectorXd& y) {
        double ee = 0, gg[15];
        solver.energy_and_gradient(*m, x0, x1, y.data(), ee, gg);
        return Eigen::VectorXd(Eigen::Map<Eigen::VectorXd>(gg, n));
      };
      const Eigen::MatrixXd Jg = test::central_difference(energy, a);
      const Eigen::MatrixXd JH = test::central_difference(gradient, a);
      const Eigen::Map<Eigen::VectorXd> gv(g, n);
      const Eigen::Map<Eigen::Matrix<double, -1, -1, Eigen::RowMajor>> Hm(H, n, n);
      REQUIRE(test::relative_error(gv.transpose(), Jg) < 1e-7);
      REQUIRE(test::relative_error(Hm, JH) < 1e-6);
      REQUIRE(test::relative_error(Hm, Hm.transpose()) < 1e-13);
    }
  }
}

TEST_CASE("non-flat metrics: converged geodesic beats the straight line, constant speed", "[ccm][geodesic]") {
  ccm::GeodesicSettings st;
  st.degree = 5;
  st.nodes = 11;
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(st);
  const auto quad = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const auto flat1 = test::one_plus_x0_squared_metric<double, 3, 8>();
  std::mt19937_64 rng(9);
  for (const auto* m : {&quad, &flat1}) {
    // (1 + x0^2) I curves strongly over [-2, 2]^3; degree 5 resolves its geodesics on [-1, 1]^3
    // (validity decreases spectrally with the degree, see the validity test).
    const double half_width = m == &quad ? 2.0 : 1.0;
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector3d x0 = 0.5 * half_width * test::uniform_in_box(rng, kLo, kHi);
      const Eigen::Vector3d x1 = 0.5 * half_width * test::uniform_in_box(rng, kLo, kHi);
      ccm::GeodesicResult<double, 3, 5> r;
      solver.solve(*m, x0, x1, nullptr, r);
      REQUIRE(r.converged);
      REQUIRE(r.metric_positive_definite);
      REQUIRE(r.energy <= straight_line_energy(*m, solver, x0, x1) * (1 + 1e-14));
      INFO("validity " << r.validity);
      REQUIRE(r.validity < 0.1);
      // Stationary: gradient ~ 0 relative to E.
      double a[12] = {}, e, g[12];
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 3; ++i) a[j * 3 + i] = r.interior[j](i);
      solver.energy_and_gradient(*m, x0, x1, a, e, g);
      REQUIRE(e == Approx(r.energy).epsilon(1e-14));
      double gmax = 0;
      for (int u = 0; u < 12; ++u) gmax = std::max(gmax, std::abs(g[u]));
      REQUIRE(gmax < 1e-5 * std::max(1.0, r.energy));
      Eigen::Vector3d g0, gs;
      r.evaluate(0.0, g0, gs);
      REQUIRE((g0 - x0).norm() < 1e-13);
      r.evaluate(1.0, g0, gs);
      REQUIRE((g0 - x1).norm() < 1e-13);
    }
  }
  // A curved case where the straight line is clearly not the geodesic for W = (1 + x0^2) I:
  // going around the x0 = 0 valley is cheaper than straight through x0 = 2.
  ccm::GeodesicResult<double, 3, 5> r;
  const Eigen::Vector3d x0(2.0, -2.0, 0.0), x1(2.0, 2.0, 0.0);
  solver.solve(flat1, x0, x1, nullptr, r);
  REQUIRE(r.converged);
  REQUIRE(r.energy < 0.9 * straight_line_energy(flat1, solver, x0, x1));
  REQUIRE(r.validity < 0.05);
}

TEST_CASE("validity measure: large away from the optimum, small at it", "[ccm][geodesic]") {
  ccm::GeodesicSettings st;
  st.degree = 5;
  st.nodes = 11;
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(st);
  const auto flat1 = test::one_plus_x0_squared_metric<double, 3, 8>();
  const Eigen::Vector3d x0(0.0, 0.0, 0.0), x1(2.0, 2.0, 0.0);  // straight-line speed^2 ~ 1 + x0^2 varies 1..5
  ccm::GeodesicSettings st0 = st;
  st0.max_iterations = 0;
  ccm::GeodesicResult<double, 3, 5> straight, opt;
  ccm::GeodesicSolver<double, 3, 5, 12>(st0).solve(flat1, x0, x1, nullptr, straight);
  solver.solve(flat1, x0, x1, nullptr, opt);
  REQUIRE_FALSE(straight.converged);
  REQUIRE(straight.validity > 0.5);
  REQUIRE(opt.validity < 0.2 * straight.validity);
  // Spectral convergence of the discretisation: validity falls with the degree.
  double previous = 1e300;
  for (int D : {3, 5, 7, 9}) {
    ccm::GeodesicSettings sd;
    sd.degree = D;
    sd.nodes = 2 * D + 1;
    ccm::GeodesicResult<double, 3, 9> r;
    ccm::GeodesicSolver<double, 3, 9, 20>(sd).solve(flat1, x0, x1, nullptr, r);
    REQUIRE(r.converged);
    INFO("degree " << D << " validity " << r.validity);
    REQUIRE(r.validity < 0.5 * previous);
    previous = r.validity;
  }
  REQUIRE(previous < 1e-3);
}

TEST_CASE("warm starts need fewer iterations than cold starts", "[ccm][geodesic]") {
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(ccm::GeodesicSettings{});
  const auto quad = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  std::mt19937_64 rng(10);
  int warm_total = 0, cold_total = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d x0 = test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Vector3d x1 = test::uniform_in_box(rng, kLo, kHi);
    ccm::GeodesicResult<double, 3, 5> prev, warm, cold;
    solver.solve(quad, x0, x1, nullptr, prev);
    // the next control step: both endpoints moved a little
    const Eigen::Vector3d y0 = x0 + 0.01 * Eigen::Vector3d(1, -0.5, 0.3);
    const Eigen::Vector3d y1 = x1 + 0.01 * Eigen::Vector3d(-0.2, 0.7, 0.1);
    solver.solve(quad, y0, y1, &prev, warm);
    solver.solve(quad, y0, y1, nullptr, cold);
    REQUIRE(warm.converged);
    REQUIRE(cold.converged);
    REQUIRE(warm.energy == Approx(cold.energy).epsilon(1e-9));
    REQUIRE(warm.iterations <= cold.iterations);
    warm_total += warm.iterations;
    cold_total += cold.iterations;
  }
  INFO("warm " << warm_total << " cold " << cold_total);
  REQUIRE(warm_total < cold_total);
}

TEST_CASE("float geodesic gives sane results", "[ccm][geodesic][float]") {
  const ccm::GeodesicSolver<double, 3, 5, 12> sd(ccm::GeodesicSettings{});
  ccm::GeodesicSettings stf;
  stf.tolerance = 1e-6;
  const ccm::GeodesicSolver<float, 3, 5, 12> sf(stf);
  const auto md = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const auto mf = ccm::to_polynomial_metric<float, 3, 8>(test::quadratic_metric_data());
  std::mt19937_64 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d x0 = test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Vector3d x1 = test::uniform_in_box(rng, kLo, kHi);
    ccm::GeodesicResult<double, 3, 5> rd;
    ccm::GeodesicResult<float, 3, 5> rf;
    sd.solve(md, x0, x1, nullptr, rd);
    sf.solve(mf, Eigen::Vector3f(x0.cast<float>()), Eigen::Vector3f(x1.cast<float>()), nullptr, rf);
    REQUIRE(rd.converged);
    REQUIRE(rf.metric_positive_definite);
    REQUIRE(rf.converged);
    REQUIRE(double(rf.energy) == Approx(rd.energy).epsilon(1e-4));
  }
}

TEST_CASE("geodesic settings are validated; NaN input does not throw from the solver", "[ccm][geodesic]") {
  using Solver = ccm::GeodesicSolver<double, 3, 5, 12>;
  ccm::GeodesicSettings st;
  st.degree = 6;
  REQUIRE_THROWS_AS(Solver(st), std::invalid_argument);
  st.degree = 3;
  st.nodes = 3;
  REQUIRE_THROWS_WITH(Solver(st), Catch::Matchers::Contains("nodes"));
  st.nodes = 8;
  st.tolerance = 0;
  REQUIRE_THROWS_WITH(Solver(st), Catch::Matchers::Contains("tolerance"));
  const Solver solver{ccm::GeodesicSettings{}};
  const auto quad = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  ccm::GeodesicResult<double, 3, 5> r;
  const Eigen::Vector3d bad(std::nan(""), 0.0, 0.0);
  REQUIRE_NOTHROW(solver.solve(quad, Eigen::Vector3d(Eigen::Vector3d::Zero()), bad, nullptr, r));
  REQUIRE_FALSE(r.converged);
}

TEST_CASE("a nearly singular W at a node is reported unusable, not as an infinite energy", "[ccm][geodesic]") {
  // Regression (fuzz_geodesic): W(x) = x1^4 x2^4 C with C positive definite is positive definite
  // wherever x1 x2 != 0, but at the start point x2 = -4.3e-81 its value is denormal, M = W^{-1}
  // overflows and E was returned as +inf with metric_positive_definite = true.
  ccm::PolynomialDualMetric<double, 3, 1> m;
  m.basis.n_terms = 1;
  m.basis.n_dep = 2;
  m.basis.dep[0] = 1;
  m.basis.dep[1] = 2;
  m.basis.exponent[0][0] = 4;
  m.basis.exponent[0][1] = 4;
  m.basis.exponent[0][2] = 0;
  Eigen::Matrix3d C;
  C << 17.7, -3.2, 5.9, -3.2, 5.0, 0.54, 5.9, 0.54, 14.0;
  m.coefficient[0] = C;
  ccm::GeodesicSettings st;
  st.degree = 5;
  st.nodes = 11;
  st.max_iterations = 30;
  st.tolerance = 1e-10;
  st.constant_metric_fast_path = false;
  const ccm::GeodesicSolver<double, 3, 6, 12> solver(st);
  const Eigen::Vector3d a(1.571044921875, -7.364501953125, -4.2738073110178844e-81);
  const Eigen::Vector3d b(15.135498046875, 0.5009765625, -18.990234375);
  ccm::GeodesicResult<double, 3, 6> r;
  solver.solve(m, a, b, nullptr, r);
  CHECK_FALSE(r.metric_positive_definite);
  CHECK_FALSE(r.converged);
  // Away from the denormal the same metric is usable and E is finite and positive.
  const Eigen::Vector3d a2(1.571044921875, -7.364501953125, -0.5);
  solver.solve(m, a2, b, nullptr, r);
  REQUIRE(r.metric_positive_definite);
  CHECK(std::isfinite(r.energy));
  CHECK(r.energy > 0.0);
}
