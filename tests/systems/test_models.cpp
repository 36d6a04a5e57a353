// Model tests: analytic Jacobians against central finite differences over each model's box,
// hand-computed values of f and B at fixed points, and the B_perp annihilator.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "ccmkit/systems/systems.hpp"
#include "test_utils.hpp"

using namespace ccmkit;

TEMPLATE_TEST_CASE("analytic Jacobians match central differences at 1000 random points", "[systems]",
                   DoubleIntegrator<double>, Manchester3<double>, Pvtol<double>, FlexibleLink<double>,
                   KinematicCar<double>) {
  using Sys = TestType;
  static_assert(ConstantInputSystem<Sys>);
  const Sys sys;
  std::mt19937_64 rng(42);
  double worst_A = 0, worst_Bu = 0;
  for (int k = 0; k < 1000; ++k) {
    const typename Sys::State x = test::uniform_in_box(rng, sys.state_lower(), sys.state_upper());
    const typename Sys::Control u = test::uniform_in_box(rng, sys.control_lower(), sys.control_upper());
    const Eigen::MatrixXd fd_A = test::central_difference([&](const typename Sys::State& y) { return sys.f(y); }, x);
    worst_A = std::max(worst_A, test::relative_error(sys.A(x), fd_A));
    const Eigen::MatrixXd fd_Bu =
        test::central_difference([&](const typename Sys::State& y) { return typename Sys::State(sys.B(y) * u); }, x);
    worst_Bu = std::max(worst_Bu, test::relative_error(sys.dBu_dx(x, u), fd_Bu));
  }
  INFO(Sys::name() << ": worst relative error of A " << worst_A << ", of d(Bu)/dx " << worst_Bu);
  CHECK(worst_A < 1e-6);
  CHECK(worst_Bu < 1e-6);
}

TEMPLATE_TEST_CASE("B_perp annihilates B and has orthonormal columns; boxes are well formed", "[systems]",
                   DoubleIntegrator<double>, Manchester3<double>, Pvtol<double>, FlexibleLink<double>,
                   KinematicCar<double>) {
  using Sys = TestType;
  const Sys sys;
  const typename Sys::State x = 0.5 * (sys.state_lower() + sys.state_upper());
  const auto P = sys.B_perp();
  CHECK((P.transpose() * sys.B(x)).cwiseAbs().maxCoeff() < 1e-14);
  CHECK((P.transpose() * P - decltype(P.transpose() * P)::Identity()).cwiseAbs().maxCoeff() < 1e-14);
  // B has full column rank, so B_perp spans the whole complement.
  Eigen::MatrixXd full(Sys::kNX, Sys::kNX);
  full << P, sys.B(x);
  CHECK(std::abs(full.determinant()) > 1e-9);
  CHECK((sys.state_lower().array() < sys.state_upper().array()).all());
  CHECK((sys.control_lower().array() < sys.control_upper().array()).all());
}

TEST_CASE("f and B at hand-computed points", "[systems]") {
  SECTION("double integrator") {
    const DoubleIntegrator<double> sys;
    const Eigen::Vector4d x(1, 2, 3, 4);
    CHECK(sys.f(x).isApprox(Eigen::Vector4d(3, 4, 0, 0)));
    Eigen::Matrix<double, 4, 2> B;
    B << 0, 0, 0, 0, 1, 0, 0, 1;
    CHECK(sys.B(x) == B);
  }
  SECTION("Manchester-3") {
    const Manchester3<double> sys;
    const Eigen::Vector3d x(1, 2, 3);
    // x1' = -1 + 3, x2' = 1 - 2 - 2*1*3 + 3, x3' = -2
    CHECK(sys.f(x).isApprox(Eigen::Vector3d(2, -4, -2)));
    CHECK(sys.B(x) == Eigen::Vector3d(0, 0, 1));
    // d(x2')/dx1 = 2 x1 - 2 x3 = -4, d(x2')/dx3 = 1 - 2 x1 = -1
    CHECK(sys.A(x)(1, 0) == Approx(-4.0));
    CHECK(sys.A(x)(1, 2) == Approx(-1.0));
  }
  SECTION("PVTOL") {
    const Pvtol<double> sys;
    Eigen::Matrix<double, 6, 1> x;
    x << 0.3, -0.2, 0.0, 1.0, 0.5, 0.2;
    Eigen::Matrix<double, 6, 1> expected;
    // phi = 0: cos = 1, sin = 0
    expected << 1.0, 0.5, 0.2, 0.5 * 0.2, -1.0 * 0.2 - 9.81, 0.0;
    CHECK((sys.f(x) - expected).norm() < 1e-12);
    x(2) = M_PI / 2;  // cos = 0, sin = 1
    expected << -0.5, 1.0, 0.2, 0.5 * 0.2 - 9.81, -0.2, 0.0;
    CHECK((sys.f(x) - expected).norm() < 1e-12);
    const auto B = sys.B(x);
    CHECK(B(4, 0) == Approx(1.0 / 0.486));
    CHECK(B(4, 1) == Approx(1.0 / 0.486));
    CHECK(B(5, 0) == Approx(0.25 / 0.00383));
    CHECK(B(5, 1) == Approx(-0.25 / 0.00383));
    CHECK(B.topRows<4>().isZero());
    // Hover: zero acceleration at phi = 0, v = 0 with u1 = u2 = m g / 2.
    const Eigen::Matrix<double, 6, 1> x0 = Eigen::Matrix<double, 6, 1>::Zero();
    CHECK(dynamics(sys, x0, sys.hover_control()).norm() < 1e-12);
  }
  SECTION("flexible link") {
    const FlexibleLink<double> sys;
    const Eigen::Vector4d x(M_PI / 2, 1.0, 0.0, 2.0);
    // x2' = (1*9.81*1/(4/3)) sin(pi/2) - (100/(4/3)) (pi/2 - 0); x4' = 100 (pi/2) - 1*2
    const Eigen::Vector4d expected(1.0, 9.81 * 0.75 - 75.0 * M_PI / 2, 2.0, 100.0 * M_PI / 2 - 2.0);
    CHECK((sys.f(x) - expected).norm() < 1e-12);
    CHECK(sys.B(x) == Eigen::Vector4d(0, 0, 0, 1));
  }
  SECTION("kinematic car") {
    const KinematicCar<double> sys;
    const Eigen::Vector4d x(1.0, -1.0, M_PI / 3, 1.5);
    CHECK((sys.f(x) - Eigen::Vector4d(0.75, 1.5 * std::sqrt(3.0) / 2, 0, 0)).norm() < 1e-12);
    Eigen::Matrix<double, 4, 2> B;
    B << 0, 0, 0, 0, 1, 0, 0, 1;
    CHECK(sys.B(x) == B);
  }
}

TEST_CASE("control clamping respects the actuator box", "[systems]") {
  const Pvtol<double> sys;
  const Eigen::Vector2d u = clamp_control(sys, Eigen::Vector2d(-5.0, 50.0));
  CHECK(u(0) == Approx(0.1 * 0.486 * 9.81));
  CHECK(u(1) == Approx(2.0 * 0.486 * 9.81));
}

TEST_CASE("cart pendulum (state-dependent B): Jacobians, d(Bu)/dx, B_perp(x) and hand-computed values", "[systems]") {
  using Sys = CartPendulum<double>;
  static_assert(StateInputSystem<Sys> && !ConstantInputSystem<Sys>);
  const Sys sys;
  std::mt19937_64 rng(43);
  double worst_A = 0, worst_Bu = 0;
  for (int k = 0; k < 1000; ++k) {
    const Sys::State x = test::uniform_in_box(rng, sys.state_lower(), sys.state_upper());
    const Sys::Control u = test::uniform_in_box(rng, sys.control_lower(), sys.control_upper());
    worst_A = std::max(worst_A, test::relative_error(sys.A(x), test::central_difference([&](const Sys::State& y) { return sys.f(y); }, x)));
    worst_Bu = std::max(worst_Bu, test::relative_error(sys.dBu_dx(x, u), test::central_difference(
                                                                           [&](const Sys::State& y) { return Sys::State(sys.B(y) * u); }, x)));
    const auto P = annihilator_at(sys, x);
    CHECK(std::abs((P.transpose() * sys.B(x))(0, 0)) < 1e-15);
    CHECK(P.norm() == Approx(1.0));
  }
  CHECK(worst_A < 1e-6);
  CHECK(worst_Bu < 1e-6);
  // theta = pi/6, omega = 2: f = (2, g sin(pi/6) / l) = (2, 9.81), B = (0, -cos(pi/6) / 0.5).
  const Sys::State x(std::asin(0.5), 2.0);
  CHECK(sys.f(x)(0) == Approx(2.0));
  CHECK(sys.f(x)(1) == Approx(9.81));
  CHECK(sys.B(x)(0) == 0.0);
  CHECK(sys.B(x)(1) == Approx(-std::sqrt(3.0)));
  // Upright with a = 0 is an equilibrium; theta = atan(a / g) is one for a constant a.
  CHECK(sys.f(Sys::State::Zero()).norm() == 0.0);
  const Sys::State lean(std::atan(3.0 / 9.81), 0.0);
  CHECK(dynamics(sys, lean, Sys::Control::Constant(3.0)).norm() < 1e-14);
}
