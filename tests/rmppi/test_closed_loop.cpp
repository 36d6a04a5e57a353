// Closed loop on the double-integrator circle task: control noise 100 times (in variance) what
// the controllers assume, plus random kicks. No NaN, control bounds hold, every report field finite.
// Also: the iLQG provider's gains match ilqg::compute_tracking_gains and are non-zero.
#include <catch2/catch.hpp>

#include <cstdio>

#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "rmppi_test_helpers.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

namespace {

using Ilqg = IlqgTrackingFeedback<DIModel>;

Ilqg ilqg_feedback(const DIModel& model) {
  Ilqg fb;
  fb.model = model;
  fb.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  fb.R = 0.2 * Mat<double, 2, 2>::Identity();
  fb.Qf = fb.Q;
  return fb;
}

template <class Report>
bool report_finite(const Report& r) {
  return r.u_applied.allFinite() && r.x_nominal.allFinite() && std::isfinite(r.free_energy_real) &&
         std::isfinite(r.free_energy_nominal) && std::isfinite(r.std_error_real) && std::isfinite(r.std_error_nominal) &&
         std::isfinite(r.effective_samples) && std::isfinite(r.free_energy_bound) &&
         std::isfinite(r.contraction_estimate) && std::isfinite(r.step_distance) && std::isfinite(r.tracking_distance);
}

// Runs `steps` closed-loop steps; returns the number of crashed steps.
template <class Controller>
int closed_loop(Controller& ctrl, const DIModel& model, const Settings<double, 2>& s, int steps, std::uint64_t seed) {
  const CircleCost<double> cost;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0, 1);
  const Eigen::Matrix2d L_true = (100.0 * s.sigma).llt().matrixL();  // variance 100x, std 10x
  State4 x = state(2.0, 0.0, 0.0, 2.0);
  int crashed = 0;
  for (int k = 0; k < steps; ++k) {
    const auto r = ctrl.step(x);
    REQUIRE(report_finite(r));
    REQUIRE((r.u_applied.array() >= s.control_lower.array()).all());
    REQUIRE((r.u_applied.array() <= s.control_upper.array()).all());
    REQUIRE(r.candidate >= -1);
    REQUIRE(r.candidate < s.candidates);
    const Control2 eps_true = L_true * normal2(g, rng);
    x = model.step(x, clamp_control(model.system, Control2(r.u_applied + eps_true)));
    if (k % 100 == 50) {  // kick: velocity and position
      x.tail<2>() += 1.0 * normal2(g, rng);
      x.head<2>() += 0.1 * normal2(g, rng);
    }
    REQUIRE(x.allFinite());
    if (cost.crashed(x)) ++crashed;
  }
  return crashed;
}

}  // namespace

TEST_CASE("iLQG provider: gains along the nominal trajectory equal ilqg::compute_tracking_gains", "[rmppi][ilqg]") {
  const DIModel model = di_model(0.02);
  Ilqg fb = ilqg_feedback(model);
  const int T = 10;
  std::vector<State4> xs(T + 1);
  std::vector<Control2> us(T, Control2(0.3, -0.2));
  xs[0] = state(2, 0, 0, 2);
  for (int t = 0; t < T; ++t) xs[static_cast<std::size_t>(t + 1)] = model.step(xs[static_cast<std::size_t>(t)], us[static_cast<std::size_t>(t)]);
  fb.update(xs.data(), us.data(), T);
  const auto ref = ilqg::compute_tracking_gains(model, xs, us, fb.Q, fb.R, fb.Qf);
  const auto view = fb.feedback();
  REQUIRE(view.horizon == T);
  for (int t = 0; t < T; ++t) {
    CHECK((view.gains[t] - ref.K[static_cast<std::size_t>(t)]).norm() == 0.0);
    CHECK(view.gains[t].norm() > 0.1);  // non-zero (they fade towards the end of a short horizon)
  }
  const State4 dx = state(0.1, -0.2, 0.05, 0.0);
  CHECK((view(3, xs[3] + dx, xs[3], us[3]) - ref.K[3] * dx).norm() < 1e-14);
  // Linear model: the linearised closed loop contracts (gamma < 1 for these weights) and is positive.
  CHECK(fb.linearised_gamma() > 0.9);
  CHECK(fb.linearised_gamma() < 1.01);
}

TEST_CASE("RMPPI with iLQG on the circle task: 5000 steps, noise 100x, kicks", "[rmppi][closed_loop]") {
  const DIModel model = di_model(0.02);
  CircleCost<double> cost;
  cost.robust = true;
  const auto s = circle_settings();
  Rmppi<DIModel, CircleCost<double>, Ilqg> rmppi(model, cost, s, ilqg_feedback(model));
  const int crashed = closed_loop(rmppi, model, s, 5000, 1);
  INFO("crashed steps " << crashed << " of 5000");
  std::printf("RMPPI circle task: %d of 5000 steps outside the annulus\n", crashed);
  CHECK(crashed < 2500);  // performance is not this test's subject; it must not fall apart
  CHECK(rmppi.gamma_estimate() > 0.0);
}

TEST_CASE("Tube-MPPI with iLQG and MPPI on the circle task: 1000 steps, noise 100x, kicks", "[rmppi][closed_loop]") {
  const DIModel model = di_model(0.02);
  CircleCost<double> cost;  // standard cost with the crash indicator
  const auto s = circle_settings();
  TubeMppi<DIModel, CircleCost<double>, Ilqg> tube(model, cost, s, ilqg_feedback(model));
  closed_loop(tube, model, s, 1000, 2);
  Mppi<DIModel, CircleCost<double>> mppi(model, cost, s);
  closed_loop(mppi, model, s, 1000, 3);
}

namespace {
// A general discrete-time model implemented through step() only (differential drive with a
// first-order lag on the wheel speeds: not of the x + (f + B u) dt form).
struct DiffDrive {
  using Scalar = double;
  using State = Vec<double, 5>;  // px, py, theta, v_left, v_right
  using Control = Vec<double, 2>;  // commanded wheel speeds
  static constexpr int kNX = 5, kNU = 2;
  double dt = 0.02, track = 0.5, tau = 0.1;
  State step(const State& x, const Control& u) const {
    State n = x;
    const double v = 0.5 * (x(3) + x(4)), w = (x(4) - x(3)) / track;
    n(0) += dt * v * std::cos(x(2) + 0.5 * dt * w);
    n(1) += dt * v * std::sin(x(2) + 0.5 * dt * w);
    n(2) += dt * w;
    const double a = std::exp(-dt / tau);  // exact lag discretisation
    n(3) = a * x(3) + (1 - a) * u(0);
    n(4) = a * x(4) + (1 - a) * u(1);
    return n;
  }
  Control control_lower() const { return Control::Constant(-2); }
  Control control_upper() const { return Control::Constant(2); }
};
static_assert(RolloutModel<DiffDrive>);
static_assert(RolloutModel<DiscretizedSystem<Manchester3<double>, RungeKutta4>>);
}  // namespace

TEST_CASE("General step() models and RK4-discretised systems run in all three controllers", "[rmppi][models]") {
  Settings<double, 2> s2;
  s2.samples = 128;
  s2.horizon = 40;
  s2.candidate_samples = 16;
  s2.lambda = 1.0;
  s2.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  QuadraticTrackingCost<double, 5> goal;
  goal.Q = Vec<double, 5>(5, 5, 0, 0, 0).asDiagonal();
  goal.Qf = 10 * goal.Q;
  goal.x_ref << 1.0, 1.0, 0, 0, 0;
  const DiffDrive dd;
  auto drive = [&](auto& ctrl) {
    Vec<double, 5> x = Vec<double, 5>::Zero();
    const double d0 = (x - goal.x_ref).head<2>().norm();
    for (int k = 0; k < 150; ++k) {
      const auto r = ctrl.step(x);
      REQUIRE(report_finite(r));
      REQUIRE((r.u_applied.cwiseAbs().array() <= 2.0).all());
      x = dd.step(x, r.u_applied);
    }
    return (x - goal.x_ref).head<2>().norm() / d0;
  };
  Mppi<DiffDrive, QuadraticTrackingCost<double, 5>> mppi(dd, goal, s2);
  CHECK(drive(mppi) < 0.3);
  Rmppi<DiffDrive, QuadraticTrackingCost<double, 5>, FixedFeedback<NoFeedback<DiffDrive>>> rmppi(dd, goal, s2);
  CHECK(drive(rmppi) < 0.3);
  TubeMppi<DiffDrive, QuadraticTrackingCost<double, 5>, FixedFeedback<NoFeedback<DiffDrive>>> tube(dd, goal, s2);
  CHECK(drive(tube) < 0.3);

  // Manchester-Slotine system with RK4 and iLQG gains: RMPPI regulates it towards 0.
  using M3 = DiscretizedSystem<Manchester3<double>, RungeKutta4>;
  M3 m3;
  m3.dt = 0.05;
  Settings<double, 1> s1;
  s1.samples = 128;
  s1.horizon = 30;
  s1.candidate_samples = 16;
  s1.lambda = 1.0;
  s1.sigma(0, 0) = 1.0;
  s1.alpha = 1e4;
  QuadraticTrackingCost<double, 3> reg;
  reg.Qf = 5 * reg.Q;
  IlqgTrackingFeedback<M3> fb;
  fb.model = m3;
  fb.R(0, 0) = 0.1;
  Rmppi<M3, QuadraticTrackingCost<double, 3>, IlqgTrackingFeedback<M3>> r3(m3, reg, s1, fb);
  Vec<double, 3> x(1.0, -1.0, 0.5);
  const double n0 = x.norm();
  for (int k = 0; k < 100; ++k) {
    const auto r = r3.step(x);
    REQUIRE(report_finite(r));
    x = m3.step(x, r.u_applied);
  }
  CHECK(x.norm() < 0.3 * n0);
}
