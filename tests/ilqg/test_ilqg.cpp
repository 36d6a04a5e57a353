// iLQG tests: exact one-step convergence and Riccati gains on a linear-quadratic problem (against a
// Riccati recursion written out here), monotone descent and dynamic feasibility on nonlinear models,
// regularisation of an indefinite Quu, control limits, closed-loop tracking, and bad input.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "ccmkit/ilqg/ilqg.hpp"
#include "ccmkit/systems/systems.hpp"
#include "test_utils.hpp"

using namespace ccmkit;
using namespace ccmkit::ilqg;

namespace {

using DI = DiscretizedSystem<DoubleIntegrator<double>, ForwardEuler>;
using M3 = DiscretizedSystem<Manchester3<double>, RungeKutta4>;
using PV = DiscretizedSystem<Pvtol<double>, RungeKutta4>;

// Independent finite-horizon discrete LQR for x+ = A x + B u, cost sum 1/2(x'Qx + u'Ru) + 1/2 x_T'Qf x_T:
// P_T = Qf, K_t = -(R + B'P B)^{-1} B'P A, P_t = Q + A'P (A + B K_t).
std::vector<Eigen::MatrixXd> riccati_gains(const Eigen::MatrixXd& A, const Eigen::MatrixXd& B, const Eigen::MatrixXd& Q,
                                           const Eigen::MatrixXd& R, const Eigen::MatrixXd& Qf, int T) {
  std::vector<Eigen::MatrixXd> K(static_cast<std::size_t>(T));
  Eigen::MatrixXd P = Qf;
  for (int t = T - 1; t >= 0; --t) {
    const Eigen::MatrixXd S = R + B.transpose() * P * B;
    K[static_cast<std::size_t>(t)] = -S.ldlt().solve(B.transpose() * P * A);
    P = Q + A.transpose() * P * (A + B * K[static_cast<std::size_t>(t)]);
    P = 0.5 * (P + P.transpose()).eval();
  }
  return K;
}

template <class Model>
std::vector<typename Model::State> rollout_states(const Model& m, const typename Model::State& x0,
                                                  const std::vector<typename Model::Control>& us) {
  std::vector<typename Model::State> xs{x0};
  for (const auto& u : us) xs.push_back(m.step(xs.back(), u));
  return xs;
}

template <class Model>
QuadraticTrackingCost<double, Model::kNX, Model::kNU> regulation_cost(const typename Model::State& x_goal,
                                                                       const typename Model::Control& u_goal,
                                                                       double q, double r, double qf) {
  using MX = Mat<double, Model::kNX, Model::kNX>;
  using MU = Mat<double, Model::kNU, Model::kNU>;
  return {MX::Identity() * q, MU::Identity() * r, MX::Identity() * qf, {x_goal}, {u_goal}};
}

}  // namespace

TEST_CASE("LQ double integrator: one iteration, Riccati gains to 1e-9", "[ilqg]") {
  const DI model{{}, 0.1};
  const int T = 40;
  Eigen::Matrix4d Q = Eigen::Vector4d(1.0, 2.0, 0.5, 0.3).asDiagonal();
  Eigen::Matrix2d R;
  R << 0.2, 0.05, 0.05, 0.1;
  const Eigen::Matrix4d Qf = 10 * Eigen::Matrix4d::Identity();
  const QuadraticTrackingCost<double, 4, 2> cost(Q, R, Qf, {Eigen::Vector4d::Zero()}, {Eigen::Vector2d::Zero()});
  IlqgSettings settings;
  settings.regularization_init = 0;
  IlqgSolver solver(model, cost, T, settings);

  const Eigen::Vector4d x0(1.0, -2.0, 0.5, 0.3);
  std::vector<Eigen::Vector2d> us(T, Eigen::Vector2d(0.3, -0.7));
  const auto r = solver.solve(rollout_states(model, x0, us), us, 20);
  CHECK(r.converged());
  CHECK(r.iterations == 1);

  // Independent truth: the Euler discretisation written out by hand.
  Eigen::Matrix4d A = Eigen::Matrix4d::Identity();
  A(0, 2) = A(1, 3) = 0.1;
  Eigen::Matrix<double, 4, 2> B = Eigen::Matrix<double, 4, 2>::Zero();
  B(2, 0) = B(3, 1) = 0.1;
  const auto K = riccati_gains(A, B, Q, R, Qf, T);
  double worst = 0;
  for (int t = 0; t < T; ++t) worst = std::max(worst, test::relative_error(r.K[std::size_t(t)], K[std::size_t(t)]));
  CHECK(worst < 1e-9);
  // The optimal controls are the LQR law along the optimal trajectory.
  double law = 0;
  for (int t = 0; t < T; ++t)
    law = std::max(law, (r.us[std::size_t(t)] - K[std::size_t(t)] * r.xs[std::size_t(t)]).norm());
  CHECK(law < 1e-9);

  // compute_tracking_gains gives the same gains along any trajectory of a linear model.
  const auto gains = compute_tracking_gains(model, r.xs, r.us, Q, R, Qf);
  REQUIRE(gains.horizon() == T);
  double worst2 = 0;
  for (int t = 0; t < T; ++t) worst2 = std::max(worst2, test::relative_error(gains.K[std::size_t(t)], K[std::size_t(t)]));
  CHECK(worst2 < 1e-9);
}

TEST_CASE("Nonlinear models: monotone cost decrease and dynamically feasible solutions", "[ilqg]") {
  std::mt19937_64 rng(7);
  SECTION("Manchester-3") {
    const M3 model{{}, 0.05};
    const auto cost = regulation_cost<M3>(M3::State::Zero(), M3::Control::Zero(), 1.0, 0.1, 10.0);
    IlqgSolver solver(model, cost, 80, model.control_lower(), model.control_upper());
    for (int trial = 0; trial < 3; ++trial) {
      const M3::State x0 = test::uniform_in_box(rng, M3::State(-2, -2, -2), M3::State(2, 2, 2));
      std::vector<M3::Control> us(80, M3::Control::Zero());
      const auto r = solver.solve(rollout_states(model, x0, us), us, 100);
      CHECK(r.converged());
      CHECK(r.cost_history.size() >= 2);
      for (std::size_t i = 1; i < r.cost_history.size(); ++i) CHECK(r.cost_history[i] < r.cost_history[i - 1]);
      for (std::size_t t = 0; t + 1 < r.xs.size(); ++t) CHECK((model.step(r.xs[t], r.us[t]) - r.xs[t + 1]).norm() < 1e-12);
      CHECK(r.xs.back().norm() < 0.1 * x0.norm());
    }
  }
  SECTION("PVTOL with rotor limits") {
    const PV model{{}, 0.02};
    const Pvtol<double> sys;
    const auto cost = regulation_cost<PV>(PV::State::Zero(), sys.hover_control(), 1.0, 0.1, 50.0);
    IlqgSolver solver(model, cost, 100, model.control_lower(), model.control_upper());
    PV::State x0;
    x0 << 1.0, -0.5, 0.3, 0.5, -0.3, 0.2;
    std::vector<PV::Control> us(100, sys.hover_control());
    const auto r = solver.solve(rollout_states(model, x0, us), us, 200);
    CHECK(r.converged());
    for (std::size_t i = 1; i < r.cost_history.size(); ++i) CHECK(r.cost_history[i] < r.cost_history[i - 1]);
    for (std::size_t t = 0; t + 1 < r.xs.size(); ++t) CHECK((model.step(r.xs[t], r.us[t]) - r.xs[t + 1]).norm() < 1e-12);
    for (const auto& u : r.us) {
      CHECK((u.array() >= model.control_lower().array() - 1e-12).all());
      CHECK((u.array() <= model.control_upper().array() + 1e-12).all());
    }
    CHECK(r.cost < 0.2 * r.cost_history.front());
  }
}

namespace {
// A cost that is concave in u near u = 0: l = 1/2 x'x + c (-1/2 |u|^2 + 1/4 sum u_i^4), so luu = c(3u^2 - 1)
// is negative definite at u = 0 and the backward pass must regularise to make progress.
struct NonconvexControlCost {
  double c = 1.0;
  double running(int, const Eigen::Vector4d& x, const Eigen::Vector2d& u) const {
    return 0.5 * x.squaredNorm() + c * (-0.5 * u.squaredNorm() + 0.25 * u.array().pow(4).sum());
  }
  double terminal(const Eigen::Vector4d& x) const { return 5.0 * x.squaredNorm(); }
  RunningCostDerivatives<double, 4, 2> running_derivatives(int t, const Eigen::Vector4d& x, const Eigen::Vector2d& u) const {
    RunningCostDerivatives<double, 4, 2> d;
    d.l = running(t, x, u);
    d.lx = x;
    d.lxx.setIdentity();
    d.lu = c * (-u.array() + u.array().pow(3)).matrix();
    d.luu = (c * (3.0 * u.array().square() - 1.0)).matrix().asDiagonal();
    return d;
  }
  TerminalCostDerivatives<double, 4> terminal_derivatives(const Eigen::Vector4d& x) const {
    return {terminal(x), 10.0 * x, 10.0 * Eigen::Matrix4d::Identity()};
  }
};
}  // namespace

TEST_CASE("Regularisation recovers from an indefinite Quu", "[ilqg]") {
  const DI model{{}, 0.05};
  const Eigen::Vector4d x0(0.5, -0.5, 0.0, 0.0);
  std::vector<Eigen::Vector2d> us(30, Eigen::Vector2d::Zero());
  IlqgSettings settings;
  settings.regularization_init = 0;
  IlqgSolver solver(model, NonconvexControlCost{}, 30, settings);
  const auto r = solver.solve(rollout_states(model, x0, us), us, 200);
  CHECK(r.regularization_increases > 0);
  CHECK(r.converged());
  CHECK(r.cost < r.cost_history.front());
  // At the solution the control cost is at one of its minima |u_i| ~ 1 (x is small), not at u = 0.
  CHECK(r.us[0].cwiseAbs().minCoeff() > 0.5);

  settings.regularization_max = 1e-3;  // too little regularisation allowed: it must say so
  IlqgSolver capped(model, NonconvexControlCost{}, 30, settings);
  CHECK(capped.solve(rollout_states(model, x0, us), us, 200).stop_reason == StopReason::kRegularizationLimit);
}

TEST_CASE("Box QP satisfies the KKT conditions on random problems", "[ilqg][boxqp]") {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0.0, 1.0);
  for (int trial = 0; trial < 500; ++trial) {
    Eigen::Matrix3d G;
    for (int i = 0; i < 9; ++i) G.data()[i] = N(rng);
    const Eigen::Matrix3d H = G * G.transpose() + 0.1 * Eigen::Matrix3d::Identity();
    const Eigen::Vector3d g(3 * N(rng), 3 * N(rng), 3 * N(rng));
    const Eigen::Vector3d lo = -Eigen::Vector3d(0.2 + std::abs(N(rng)), 0.2 + std::abs(N(rng)), 0.2 + std::abs(N(rng)));
    const Eigen::Vector3d hi = -lo;
    const auto r = solve_box_qp<double, 3>(H, g, lo, hi, Eigen::Vector3d::Zero(), 100);
    REQUIRE(r.ok);
    const Eigen::Vector3d grad = g + H * r.d;
    for (int i = 0; i < 3; ++i) {
      CHECK(r.d(i) >= lo(i) - 1e-12);
      CHECK(r.d(i) <= hi(i) + 1e-12);
      if (r.d(i) <= lo(i) + 1e-9) CHECK(grad(i) >= -1e-7);
      else if (r.d(i) >= hi(i) - 1e-9) CHECK(grad(i) <= 1e-7);
      else CHECK(std::abs(grad(i)) < 1e-7);
    }
  }
}

TEST_CASE("Tracking gains bring perturbed Manchester-3 and PVTOL starts back to the reference", "[ilqg][feedback]") {
  static_assert(TrackingFeedback<GainScheduleFeedback<Manchester3<double>>, Manchester3<double>>);
  static_assert(std::is_trivially_copyable_v<GainScheduleFeedback<Manchester3<double>>>);
  // Nominal: an iLQG trajectory from x* (0) = (1.5, -1, 0.5) to the origin.
  const M3 model{{}, 0.02};
  const int T = 150;
  const auto cost = regulation_cost<M3>(M3::State::Zero(), M3::Control::Zero(), 1.0, 0.1, 10.0);
  IlqgSolver solver(model, cost, T, model.control_lower(), model.control_upper());
  const M3::State x_star0(1.5, -1.0, 0.5);
  std::vector<M3::Control> us(T, M3::Control::Zero());
  const auto nominal = solver.solve(rollout_states(model, x_star0, us), us, 100);
  REQUIRE(nominal.converged());
  const auto gains = compute_tracking_gains(model, nominal.xs, nominal.us, Eigen::Matrix3d::Identity() * 10,
                                            Eigen::Matrix<double, 1, 1>::Identity(), Eigen::Matrix3d::Identity() * 10);
  const auto fb = gains.feedback();
  // Closed loop from a perturbed start, and open loop (nominal controls only) for comparison.
  M3::State x = x_star0 + M3::State(0.3, -0.3, 0.4), x_open = x;
  for (int t = 0; t < T; ++t) {
    const auto& xs = nominal.xs[std::size_t(t)];
    const auto& u = nominal.us[std::size_t(t)];
    x = model.step(x, u + fb(t, x, xs, u));
    x_open = model.step(x_open, u);
  }
  const double closed_err = (x - nominal.xs.back()).norm();
  const double open_err = (x_open - nominal.xs.back()).norm();
  CHECK(closed_err < 0.05 * 0.583);  // initial offset norm is 0.583
  CHECK(closed_err < 0.2 * open_err);
  // Beyond the horizon the last gain is held; before 0 the first.
  const M3::State dx(0.1, 0.2, 0.3);
  CHECK((fb(T + 5, dx, M3::State::Zero(), M3::Control::Zero()) - gains.K.back() * dx).norm() < 1e-15);
  CHECK((fb(-1, dx, M3::State::Zero(), M3::Control::Zero()) - gains.K.front() * dx).norm() < 1e-15);
}

TEST_CASE("Bad input throws with the offending value named", "[ilqg][errors]") {
  const DI model{{}, 0.1};
  const auto cost = regulation_cost<DI>(DI::State::Zero(), DI::Control::Zero(), 1, 1, 1);
  using Catch::Matchers::Contains;
  CHECK_THROWS_WITH(IlqgSolver(model, cost, 0), Contains("horizon = 0") && Contains(">= 1"));
  IlqgSolver solver(model, cost, 10);
  std::vector<DI::Control> us(10, DI::Control::Zero());
  std::vector<DI::State> xs(11, DI::State::Zero());
  CHECK_THROWS_WITH(solver.solve(xs, std::vector<DI::Control>(9, DI::Control::Zero())), Contains("9 controls"));
  CHECK_THROWS_WITH(solver.solve(std::vector<DI::State>(5, DI::State::Zero()), us), Contains("5 states"));
  auto bad_us = us;
  bad_us[3](1) = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_WITH(solver.solve(xs, bad_us), Contains("us_init at index 3") && Contains("NaN or Inf"));
  auto bad_xs = xs;
  bad_xs[0](2) = std::numeric_limits<double>::infinity();
  CHECK_THROWS_WITH(solver.solve(bad_xs, us), Contains("xs_init at index 0"));
  Eigen::Matrix2d R_bad;
  R_bad << 1, 0, 0, -1;
  CHECK_THROWS_WITH((QuadraticTrackingCost<double, 4, 2>(Eigen::Matrix4d::Identity(), R_bad, Eigen::Matrix4d::Identity(),
                                                         {DI::State::Zero()}, {DI::Control::Zero()})),
                    Contains("R") && Contains("positive definite"));
  Eigen::Matrix2d R_asym;
  R_asym << 1, 0.5, 0, 1;
  CHECK_THROWS_WITH((QuadraticTrackingCost<double, 4, 2>(Eigen::Matrix4d::Identity(), R_asym, Eigen::Matrix4d::Identity(),
                                                         {DI::State::Zero()}, {DI::Control::Zero()})),
                    Contains("not symmetric"));
  CHECK_THROWS_WITH(compute_tracking_gains(model, xs, std::vector<DI::Control>(3, DI::Control::Zero()),
                                           Eigen::Matrix4d::Identity(), Eigen::Matrix2d::Identity(), Eigen::Matrix4d::Identity()),
                    Contains("11 states"));
  IlqgSettings s;
  s.regularization_factor = 0.5;
  CHECK_THROWS_WITH(IlqgSolver(model, cost, 10, s), Contains("regularization_factor = 0.5"));
}
