// Discretisation tests: closed forms on the double integrator, convergence order, and the discrete
// Jacobians of both integrators against finite differences of the discrete step.
#include <catch2/catch.hpp>

#include <cmath>
#include <random>

#include "ccmkit/systems/systems.hpp"
#include "test_utils.hpp"

using namespace ccmkit;

TEST_CASE("Euler and RK4 steps of the double integrator match closed forms", "[systems][discretization]") {
  const DoubleIntegrator<double> sys;
  const Eigen::Vector4d x(1, 2, 3, 4);
  const Eigen::Vector2d u(0.5, -1.0), eps(0.1, 0.2);
  const Eigen::Vector4d w(0.01, -0.02, 0.03, -0.04);
  const double dt = 0.1;
  const Eigen::Vector2d a = u + eps;
  // Euler, eq. 1: p+ = p + v dt, v+ = v + (u + eps) dt, plus w.
  Eigen::Vector4d euler;
  euler << x.head<2>() + x.tail<2>() * dt, x.tail<2>() + a * dt;
  CHECK((disturbed_step<ForwardEuler>(sys, x, u, eps, w, dt) - (euler + w)).norm() < 1e-14);
  // RK4 is exact for constant acceleration: p+ = p + v dt + a dt^2 / 2.
  Eigen::Vector4d exact;
  exact << x.head<2>() + x.tail<2>() * dt + 0.5 * a * dt * dt, x.tail<2>() + a * dt;
  CHECK((disturbed_step<RungeKutta4>(sys, x, u, eps, w, dt) - (exact + w)).norm() < 1e-14);
}

TEST_CASE("RK4 is fourth order and Euler first order on Manchester-3", "[systems][discretization]") {
  const Manchester3<double> sys;
  const Eigen::Vector3d x0(0.5, -0.3, 0.2);
  const Eigen::Matrix<double, 1, 1> u(0.7);
  auto integrate = [&](auto integ, int steps, double horizon) {
    Eigen::Vector3d x = x0;
    for (int k = 0; k < steps; ++k) x = decltype(integ)::step(sys, x, u, horizon / steps);
    return x;
  };
  const Eigen::Vector3d ref = integrate(RungeKutta4{}, 4096, 1.0);
  const double e_rk_1 = (integrate(RungeKutta4{}, 16, 1.0) - ref).norm();
  const double e_rk_2 = (integrate(RungeKutta4{}, 32, 1.0) - ref).norm();
  const double e_eu_1 = (integrate(ForwardEuler{}, 64, 1.0) - ref).norm();
  const double e_eu_2 = (integrate(ForwardEuler{}, 128, 1.0) - ref).norm();
  INFO("RK4 error ratio " << e_rk_1 / e_rk_2 << ", Euler error ratio " << e_eu_1 / e_eu_2);
  CHECK(e_rk_1 / e_rk_2 == Approx(16.0).epsilon(0.15));
  CHECK(e_eu_1 / e_eu_2 == Approx(2.0).epsilon(0.1));
}

TEMPLATE_TEST_CASE("discrete Jacobians match finite differences of the discrete step", "[systems][discretization]",
                   DoubleIntegrator<double>, Manchester3<double>, Pvtol<double>, FlexibleLink<double>,
                   KinematicCar<double>) {
  using Sys = TestType;
  using State = typename Sys::State;
  using Control = typename Sys::Control;
  const Sys sys;
  std::mt19937_64 rng(7);
  const double dt = 0.02;
  double worst = 0;
  for (int k = 0; k < 200; ++k) {
    const State x = test::uniform_in_box(rng, sys.state_lower(), sys.state_upper());
    const Control u = test::uniform_in_box(rng, sys.control_lower(), sys.control_upper());
    auto check = [&](auto integ) {
      using I = decltype(integ);
      const DiscreteJacobians<Sys> J = I::jacobians(sys, x, u, dt);
      const Eigen::MatrixXd fdx = test::central_difference([&](const State& y) { return I::step(sys, y, u, dt); }, x);
      const Eigen::MatrixXd fdu = test::central_difference([&](const Control& v) { return I::step(sys, x, v, dt); }, u);
      worst = std::max({worst, test::relative_error(J.Ad, fdx), test::relative_error(J.Bd, fdu)});
    };
    check(ForwardEuler{});
    check(RungeKutta4{});
  }
  INFO(Sys::name() << ": worst relative error " << worst);
  CHECK(worst < 1e-6);
}
