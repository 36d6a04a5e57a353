// The three geodesic back ends solve the same discretised problem: they agree on E.

#include <catch2/catch.hpp>
#include <random>

#include "ccmkit/ccm/geodesic_backends.hpp"
#include "metric_fixtures.hpp"
#include "test_utils.hpp"

using namespace ccmkit;

namespace {
const Eigen::Vector3d kLo = Eigen::Vector3d::Constant(-2.0);
const Eigen::Vector3d kHi = Eigen::Vector3d::Constant(2.0);
}  // namespace

TEST_CASE("Ceres residuals: sum r^2 = E and the analytic Jacobian matches finite differences", "[ccm][geodesic]") {
  ccm::GeodesicSettings st;
  st.degree = 4;
  st.nodes = 9;
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(st);
  const auto quad = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  std::mt19937_64 rng(21);
  const int n = solver.unknowns(), m = 3 * solver.nodes();
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::Vector3d x0 = 0.5 * test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Vector3d x1 = 0.5 * test::uniform_in_box(rng, kLo, kHi);
    const Eigen::VectorXd a = 0.2 * Eigen::VectorXd::Random(n);
    Eigen::VectorXd r(m);
    Eigen::Matrix<double, -1, -1, Eigen::RowMajor> J(m, n);
    REQUIRE(ccm::geodesic_residuals(solver, quad, x0, x1, a.data(), r.data(), J.data()));
    double e = 0;
    REQUIRE(solver.energy_and_gradient(quad, x0, x1, a.data(), e, nullptr));
    REQUIRE(r.squaredNorm() == Approx(e).epsilon(1e-13));
    auto res = [&](const Eigen::VectorXd& y) {
      Eigen::VectorXd rr(m);
      ccm::geodesic_residuals(solver, quad, x0, x1, y.data(), rr.data(), nullptr);
      return rr;
    };
    REQUIRE(test::relative_error(J, test::central_difference(res, a)) < 1e-7);
  }
}

TEST_CASE("builtin, NLopt and Ceres agree on the geodesic energy to 1e-6", "[ccm][geodesic][backends]") {
  ccm::GeodesicSettings st;
  st.degree = 4;
  st.nodes = 9;
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(st);
  const auto quad = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const auto flat1 = test::one_plus_x0_squared_metric<double, 3, 8>();
  // the certified Manchester-3 metric of the offline synthesiser
  const auto m3 = ccm::to_polynomial_metric<double, 3, 8>(
      ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json"));
  std::mt19937_64 rng(22);
  for (const auto* metric : {&quad, &flat1, &m3}) {
    for (int trial = 0; trial < 8; ++trial) {
      const double hw = metric == &flat1 ? 0.5 : 1.0;
      const Eigen::Vector3d x0 = hw * test::uniform_in_box(rng, kLo, kHi);
      const Eigen::Vector3d x1 = hw * test::uniform_in_box(rng, kLo, kHi);
      ccm::GeodesicResult<double, 3, 5> rb;
      ccm::solve_geodesic(ccm::GeodesicBackend::Builtin, solver, *metric, x0, x1, nullptr, rb);
      REQUIRE(rb.converged);
      double a0[12] = {}, e_line = 0;
      solver.energy_and_gradient(*metric, x0, x1, a0, e_line, nullptr);
      REQUIRE(rb.energy <= e_line);
      for (auto be : {ccm::GeodesicBackend::NLopt, ccm::GeodesicBackend::Ceres}) {
        if (!ccm::geodesic_backend_available(be)) {
          WARN("back end " << ccm::to_string(be) << " not built; agreement not checked");
          ccm::GeodesicResult<double, 3, 5> r;
          REQUIRE_THROWS_AS(ccm::solve_geodesic(be, solver, *metric, x0, x1, nullptr, r), std::runtime_error);
          continue;
        }
        for (auto alg : {ccm::NloptAlgorithm::LBFGS, ccm::NloptAlgorithm::SLSQP}) {
          if (be == ccm::GeodesicBackend::Ceres && alg == ccm::NloptAlgorithm::SLSQP) continue;
          ccm::ExternalBackendSettings ext;
          ext.nlopt_algorithm = alg;
          ccm::GeodesicResult<double, 3, 5> r;
          ccm::solve_geodesic(be, solver, *metric, x0, x1, nullptr, r, ext);
          INFO(ccm::to_string(be) << " alg " << int(alg) << " E " << r.energy << " builtin " << rb.energy);
          REQUIRE(r.metric_positive_definite);
          REQUIRE(std::abs(r.energy - rb.energy) <= 1e-6 * rb.energy);
          REQUIRE(r.energy <= e_line * (1 + 1e-12));
          REQUIRE(r.validity == Approx(rb.validity).margin(1e-3));
        }
      }
    }
  }
}
