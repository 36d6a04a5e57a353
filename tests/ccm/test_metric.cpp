// Metric evaluator and CCM conditions against finite differences and closed forms.

#include <catch2/catch.hpp>

#include <Eigen/Eigenvalues>
#include <random>

#include "ccmkit/ccm/ccm_conditions.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "metric_fixtures.hpp"
#include "test_utils.hpp"

using namespace ccmkit;
using Metric3 = ccm::PolynomialDualMetric<double, 3, 8>;
static const Eigen::Vector3d kLo = Eigen::Vector3d::Constant(-2.0);
static const Eigen::Vector3d kHi = Eigen::Vector3d::Constant(2.0);

TEST_CASE("monomial basis derivatives match finite differences", "[ccm][metric]") {
  ccm::MonomialBasis<3, 8> b;
  b.n_terms = 5;
  b.n_dep = 2;
  b.dep[0] = 2;
  b.dep[1] = 0;
  const int ex[5][2] = {{0, 0}, {1, 0}, {3, 1}, {2, 2}, {0, 4}};
  for (int i = 0; i < 5; ++i)
    for (int a = 0; a < 2; ++a) b.exponent[i][a] = ex[i][a];
  std::mt19937_64 rng(1);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d x = test::uniform_in_box(rng, kLo, kHi);
    double m[8], dm[8][3], d2m[8][3][3];
    b.values_d2(x, m, dm, d2m);
    for (int i = 0; i < 5; ++i) {
      const double direct = std::pow(x(2), ex[i][0]) * std::pow(x(0), ex[i][1]);
      REQUIRE(m[i] == Approx(direct).epsilon(1e-14).margin(1e-14));
      auto mono = [&](const Eigen::Vector3d& y) {
        double v[8];
        b.values(y, v);
        return Eigen::Matrix<double, 1, 1>(v[i]);
      };
      const Eigen::MatrixXd J = test::central_difference(mono, x);
      for (int a = 0; a < 2; ++a) REQUIRE(dm[i][a] == Approx(J(0, b.dep[a])).epsilon(1e-6).margin(1e-7));
      for (int a = 0; a < 2; ++a) {
        auto dmono = [&](const Eigen::Vector3d& y) {
          double v[8], dv[8][3];
          b.values_d1(y, v, dv);
          return Eigen::Matrix<double, 1, 1>(dv[i][a]);
        };
        const Eigen::MatrixXd H = test::central_difference(dmono, x);
        for (int c = 0; c < 2; ++c) REQUIRE(d2m[i][a][c] == Approx(H(0, b.dep[c])).epsilon(1e-6).margin(1e-6));
      }
    }
  }
}

TEST_CASE("metric W, dW, M, dM and rho are consistent with finite differences", "[ccm][metric]") {
  const auto m = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  std::mt19937_64 rng(2);
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d x = test::uniform_in_box(rng, kLo, kHi);
    ccm::MetricPoint<double, 3> p;
    m.evaluate(x, p);
    REQUIRE(p.positive_definite);
    REQUIRE(test::relative_error(p.M * p.W, Eigen::Matrix3d::Identity()) < 1e-13);
    REQUIRE(test::relative_error(p.L * p.L.transpose(), p.W) < 1e-13);
    // direct sum
    const double x0 = x(0), x1 = x(1);
    const double mono[6] = {1, x0, x1, x0 * x0, x0 * x1, x1 * x1};
    Eigen::Matrix3d Wd = Eigen::Matrix3d::Zero();
    for (int i = 0; i < 6; ++i) Wd += m.coefficient[i] * mono[i];
    REQUIRE(test::relative_error(p.W, Wd) < 1e-14);
    for (int j = 0; j < 3; ++j) {
      auto Wj = [&](const Eigen::Vector3d& y) {
        Eigen::Matrix3d w = m.W(y);
        return Eigen::Matrix<double, 9, 1>(Eigen::Map<Eigen::Matrix<double, 9, 1>>(w.data()));
      };
      auto Mj = [&](const Eigen::Vector3d& y) {
        Eigen::Matrix3d mm = Eigen::Matrix3d::Zero();
        REQUIRE(m.M(y, mm));
        return Eigen::Matrix<double, 9, 1>(Eigen::Map<Eigen::Matrix<double, 9, 1>>(mm.data()));
      };
      const Eigen::MatrixXd JW = test::central_difference(Wj, x);
      const Eigen::MatrixXd JM = test::central_difference(Mj, x);
      const Eigen::Matrix3d dWfd = Eigen::Map<const Eigen::Matrix3d>(JW.col(j).data());
      const Eigen::Matrix3d dMfd = Eigen::Map<const Eigen::Matrix3d>(JM.col(j).data());
      REQUIRE(test::relative_error(p.dW[j], dWfd) < 1e-7);
      REQUIRE(test::relative_error(p.dM[j], dMfd) < 1e-7);
    }
    REQUIRE(p.dW[2].norm() == 0.0);  // W does not depend on x2
    REQUIRE(m.rho(x) == Approx(2.0 + x0 * x0).epsilon(1e-14));
  }
}

TEST_CASE("metric evaluator works in float", "[ccm][metric][float]") {
  const auto md = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const auto mf = ccm::to_polynomial_metric<float, 3, 8>(test::quadratic_metric_data());
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d x = test::uniform_in_box(rng, kLo, kHi);
    ccm::MetricPoint<double, 3> pd;
    ccm::MetricPoint<float, 3> pf;
    md.evaluate(x, pd);
    mf.evaluate(Eigen::Vector3f(x.cast<float>()), pf);
    REQUIRE(pf.positive_definite);
    REQUIRE(test::relative_error(pf.M.cast<double>(), pd.M) < 1e-5);
    for (int j = 0; j < 3; ++j) REQUIRE(test::relative_error(pf.dM[j].cast<double>(), pd.dM[j]) < 1e-5);
  }
}

TEST_CASE("non-positive-definite W is reported, not inverted", "[ccm][metric]") {
  Eigen::Matrix3d W0 = Eigen::Matrix3d::Identity();
  W0(2, 2) = -1.0;
  const auto m = Metric3::constant(W0, 1.0);
  ccm::MetricPoint<double, 3> p;
  m.evaluate(Eigen::Vector3d(Eigen::Vector3d::Zero()), p);
  REQUIRE_FALSE(p.positive_definite);
  REQUIRE(m.is_constant());
}

TEST_CASE("double-integrator C1 matches the closed form 2 (b + lambda a) I", "[ccm][conditions]") {
  const DoubleIntegrator<double> sys;
  for (const auto& q : ccm::kPublishedDoubleIntegratorMetrics) {
    auto m = ccm::double_integrator_constant_metric(q);
    std::mt19937_64 rng(4);
    const Eigen::Vector4d x = test::uniform_in_box(rng, Eigen::Vector4d(sys.state_lower()), Eigen::Vector4d(sys.state_upper()));
    const Eigen::Matrix2d C1 = ccm::c1_matrix(sys, m, x, q.lambda);
    REQUIRE(test::relative_error(C1, 2.0 * (q.b + q.lambda * q.a) * Eigen::Matrix2d::Identity()) < 1e-14);
    REQUIRE(ccm::max_symmetric_eigenvalue(C1) < 0.0);  // the published metrics are CCMs
    // a larger rate breaks it: b + lambda a >= 0 for lambda >= -b / a
    const Eigen::Matrix2d C1bad = ccm::c1_matrix(sys, m, x, -q.b / q.a + 0.1);
    REQUIRE(ccm::max_symmetric_eigenvalue(C1bad) > 0.0);
  }
}

TEST_CASE("published double-integrator metrics: exact bounds, lookup by rate, invalid coefficients rejected",
          "[ccm][metric]") {
  for (const auto& q : ccm::kPublishedDoubleIntegratorMetrics) {
    const auto m = ccm::published_double_integrator_metric(q.lambda);
    REQUIRE(m.is_constant());
    REQUIRE(m.lambda == q.lambda);
    // the closed-form bounds against a numerical eigen-decomposition of the assembled 4 x 4 W
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> eig(m.coefficient[0]);
    REQUIRE(m.w_lower == Approx(eig.eigenvalues()(0)).epsilon(1e-13));
    REQUIRE(m.w_upper == Approx(eig.eigenvalues()(3)).epsilon(1e-13));
    REQUIRE(m.coefficient[0](0, 2) == q.b);
    REQUIRE(m.coefficient[0](3, 3) == q.c);
    // float instantiation: same matrix up to rounding
    const auto mf = ccm::published_double_integrator_metric<float>(q.lambda);
    REQUIRE(double(mf.w_lower) == Approx(m.w_lower).epsilon(1e-6));
  }
  CHECK_THROWS_WITH(ccm::published_double_integrator_metric(1.0), Catch::Contains("lambda = 1.0") &&
                                                                      Catch::Contains("0.8, 1.5, 3.5"));
  // not positive definite: a c = b^2
  CHECK_THROWS_WITH(ccm::double_integrator_constant_metric({0.8, 1.0, -2.0, 4.0}),
                    Catch::Contains("not positive definite"));
  // positive definite, but b + lambda a = -1.9129 + 1.0 * 2.0459 > 0: no CCM at rate 1
  CHECK_THROWS_WITH(ccm::double_integrator_constant_metric({1.0, 2.0459, -1.9129, 5.2164}),
                    Catch::Contains("no CCM") && Catch::Contains("lambda = 1.0"));
}

TEST_CASE("contraction matrix uses d_f W (finite-difference check on Manchester-3)", "[ccm][conditions]") {
  const Manchester3<double> sys;
  auto m = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Vector3d x = test::uniform_in_box(rng, kLo, kHi);
    const double lambda = 0.7, h = 1e-6;
    const Eigen::Vector3d f = sys.f(x);
    const Eigen::Matrix3d dfW = (m.W(Eigen::Vector3d(x + h * f)) - m.W(Eigen::Vector3d(x - h * f))) / (2 * h);
    const Eigen::Matrix3d A = sys.A(x), W = m.W(x);
    const Eigen::Matrix3d expected = -dfW + A * W + W * A.transpose() + 2 * lambda * W;
    REQUIRE(test::relative_error(ccm::contraction_matrix(sys, m, x, lambda), expected) < 1e-7);
    const Eigen::Matrix2d C1 = ccm::c1_matrix(sys, m, x, lambda);
    REQUIRE(test::relative_error(C1, expected.topLeftCorner<2, 2>()) < 1e-7);
    const Eigen::Matrix3d R = ccm::rho_form_matrix(sys, m, x, lambda);
    Eigen::Matrix3d BBt = Eigen::Matrix3d::Zero();
    BBt(2, 2) = 1.0;
    REQUIRE(test::relative_error(R, expected - (2.0 + x(0) * x(0)) * BBt) < 1e-7);
    REQUIRE(ccm::killing_violation(sys, m, x) == 0.0);  // W independent of the actuated x2
    const auto chk = ccm::check_ccm_at(sys, m, x);
    REQUIRE(chk.c1_max_eig == Approx(ccm::max_symmetric_eigenvalue(ccm::c1_matrix(sys, m, x, m.lambda))));
    REQUIRE(chk.w_min_eig <= chk.w_max_eig);
  }
  // A metric depending on the actuated state violates the Killing condition.
  auto bad = m;
  bad.basis.dep[1] = 2;
  REQUIRE(ccm::killing_violation(sys, bad, Eigen::Vector3d(0.3, -0.2, 0.5)) > 1e-3);
}

namespace {
// The 1-D double integrator z1' = z2, z2' = u in the coordinates x = (z1 + z2^2 / 2, z2):
// x1' = x2 + x2 u, x2' = u, so B(x) = (x2, 1), d b / dx = [[0, 1], [0, 0]], B_perp(x) = (1, -x2) / |.|.
// Killing's condition is coordinate-free: W(x) = D W0 D^T with D = dx/dz = [[1, x2], [0, 1]] and a
// constant W0 satisfies C2 exactly; the constant W0 itself does not (in x coordinates).
struct ShearedDoubleIntegrator : SystemTypes<double, 2, 1> {
  static constexpr bool kConstantInputMatrix = false;
  static constexpr const char* name() { return "sheared_double_integrator"; }
  State f(const State& x) const { return State(x(1), 0.0); }
  InputMatrix B(const State& x) const { return InputMatrix(x(1), 1.0); }
  StateMatrix A(const State&) const { return (StateMatrix() << 0, 1, 0, 0).finished(); }
  StateMatrix dBu_dx(const State&, const Control& u) const { return (StateMatrix() << 0, u(0), 0, 0).finished(); }
  Annihilator B_perp(const State& x) const { return Annihilator(1.0, -x(1)) / std::sqrt(1.0 + x(1) * x(1)); }
  State state_lower() const { return State(-2, -1); }
  State state_upper() const { return State(2, 1); }
  Control control_lower() const { return Control::Constant(-5); }
  Control control_upper() const { return Control::Constant(5); }
};
}  // namespace

TEST_CASE("Killing condition with a state-dependent B: d b / dx terms (transported metric passes, constant fails)",
          "[ccm][conditions]") {
  static_assert(StateInputSystem<ShearedDoubleIntegrator>);
  const ShearedDoubleIntegrator sys;
  const double a = 1.674, b = -1.359, c = 3.855;
  ccm::PolynomialDualMetric<double, 2, 8> transported;  // W = D W0 D^T in the basis (1, x2, x2^2)
  transported.basis.n_terms = 3;
  transported.basis.n_dep = 1;
  transported.basis.dep[0] = 1;
  for (int i = 0; i < 3; ++i) transported.basis.exponent[i][0] = i;
  transported.coefficient[0] << a, b, b, c;
  transported.coefficient[1] << 2 * b, c, c, 0;
  transported.coefficient[2] << c, 0, 0, 0;
  const auto constant = ccm::PolynomialDualMetric<double, 2, 8>::constant((Eigen::Matrix2d() << a, b, b, c).finished(), 0.8);
  std::mt19937_64 rng(9);
  double worst_constant = 0;
  for (int k = 0; k < 50; ++k) {
    const Eigen::Vector2d x = test::uniform_in_box(rng, sys.state_lower(), sys.state_upper());
    CHECK(std::abs(sys.B_perp(x).dot(sys.B(x))) < 1e-15);
    CHECK(ccm::killing_violation(sys, transported, x) < 1e-12);
    // Constant W0 (d_b W0 = 0), db/dx = e1 e2^T, p = B_perp(x):
    // K = p^T (-(db/dx) W0 - W0 (db/dx)^T) p = -2 p1 (W0 p)_2 (closed form).
    const Eigen::Vector2d p = sys.B_perp(x);
    const double expected = std::abs(2.0 * p(0) * (b * p(0) + c * p(1)));
    CHECK(ccm::killing_violation(sys, constant, x) == Approx(expected).epsilon(1e-12));
    worst_constant = std::max(worst_constant, expected);
    // C1 with B_perp(x): B_perp^T C B_perp.
    const Eigen::Matrix2d C = ccm::contraction_matrix(sys, transported, x, 0.8);
    CHECK(ccm::c1_matrix(sys, transported, x, 0.8)(0, 0) == Approx(p.dot(C * p)).epsilon(1e-12));
  }
  CHECK(worst_constant > 0.1);
}
