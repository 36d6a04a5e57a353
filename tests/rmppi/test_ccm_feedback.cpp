// RMPPI with CCM feedback (ccm module) on the double integrator: the feedback plugs in through
// FixedFeedback, real rollouts carry it, Lemma 3 uses gamma = exp(-lambda dt) and c = sqrt(cond(M));
// and on the cart pendulum, whose input matrix depends on the state (certified metric file).
#include <catch2/catch.hpp>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/systems/cart_pendulum.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "rmppi_test_helpers.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

namespace {
using Ccm = ccm::CcmFeedback<DI, 1>;
// Published constant metric for lambda = 0.8 (docs/models.md sec. 1) with its exact bounds.
Ccm make_ccm(double& w_lower, double& w_upper) {
  const auto metric = ccm::published_double_integrator_metric(0.8);
  w_lower = metric.w_lower;
  w_upper = metric.w_upper;
  return Ccm(DI{}, metric);
}
}  // namespace

TEST_CASE("RMPPI with CCM feedback on the circle task", "[rmppi][ccm]") {
  double wl = 0, wu = 0;
  const Ccm ccm = make_ccm(wl, wu);
  static_assert(RolloutFeedback<Ccm, DIModel>);
  const DIModel model = di_model(0.02);
  CircleCost<double> cost;
  cost.robust = true;
  Settings<double, 2> s = circle_settings();
  const auto ci = ccm_contraction_inputs(wl, wu, 0.8, model.dt);
  s.lemma3.gamma = ci.gamma;
  s.lemma3.tracking_constant = ci.tracking_constant;
  CHECK(ci.tracking_constant == Approx(std::sqrt(wu / wl)));
  Rmppi<DIModel, CircleCost<double>, FixedFeedback<Ccm>> rmppi(model, cost, s, FixedFeedback<Ccm>{ccm});
  // The feedback is non-zero off the nominal and enters the real rollouts.
  const State4 x = state(2.0, 0.0, 0.0, 2.0), xn = state(2.1, 0.0, 0.0, 1.8);
  CHECK(ccm(0, x, xn, Control2::Zero()).norm() > 1e-3);
  rmppi.set_nominal_state(xn);
  const auto r0 = rmppi.step(x);
  double max_gap = 0;
  for (const auto& a : rmppi.last_augmented_costs()) max_gap = std::max(max_gap, std::abs(a.hat - a.real_state));
  CHECK(max_gap > 0);  // S^ - S(x) = lambda (1 - beta) sum 1/2 k^T Sigma^-1 k > 0
  const Lemma3Diagnostics<double> diagnostics(s.lemma3);
  CHECK(diagnostics.evaluate(r0).gamma == Approx(ci.gamma));
  State4 xs = x;
  for (int k = 0; k < 60; ++k) {
    const auto r = rmppi.step(xs);
    REQUIRE(r.u_applied.allFinite());
    REQUIRE(std::isfinite(diagnostics.evaluate(r).rhs));
    REQUIRE((r.u_applied.cwiseAbs().array() <= 5.0).all());
    xs = model.step(xs, r.u_applied);
    if (k == 30) xs(2) += 1.0;
  }
  CHECK(!cost.crashed(xs));
}

namespace {
struct CartPendulumRun {
  double E0 = 0, mean_E = 0, max_E = 0, final_theta = 0;
  bool feedback_active = false;
};

// RMPPI on the cart pendulum (RK4, dt = 0.02) from the tilted, moving real state (0.3, -0.4) with
// the nominal at the upright, 100 steps, with the feedback provider P. E is the Riemannian energy
// between the real state and the step's nominal under the certified metric.
template <class P>
CartPendulumRun run_cart_pendulum(const ccm::CcmFeedback<CartPendulum<double>, 8>& ccm, P provider) {
  using Model = DiscretizedSystem<CartPendulum<double>, RungeKutta4>;
  Model model;
  model.dt = 0.02;
  QuadraticTrackingCost<double, 2> cost;
  cost.Q = Eigen::Vector2d(20.0, 1.0).asDiagonal();
  cost.Qf = 10.0 * cost.Q;
  Settings<double, 1> s;
  s.samples = 64;
  s.horizon = 30;
  s.candidates = 9;
  s.candidate_samples = 8;
  s.lambda = 1.0;
  s.sigma = Mat<double, 1, 1>::Constant(4.0);
  s.control_lower = Vec<double, 1>::Constant(-30.0);
  s.control_upper = Vec<double, 1>::Constant(30.0);
  s.seed = 2030;
  s.alpha = 1e-9;
  Rmppi<Model, QuadraticTrackingCost<double, 2>, P> rmppi(model, cost, s, provider);
  Vec<double, 2> x(0.3, -0.4);
  rmppi.set_nominal_state(Vec<double, 2>::Zero());
  CartPendulumRun out;
  out.E0 = ccm.compute(x, Vec<double, 2>::Zero(), Vec<double, 1>::Zero()).energy;
  const int steps = 100;
  for (int k = 0; k < steps; ++k) {
    const auto r = rmppi.step(x);
    REQUIRE(r.u_applied.allFinite());
    REQUIRE(std::abs(r.u_applied(0)) <= 30.0);
    const auto fb = ccm.compute(x, r.x_nominal, Vec<double, 1>::Zero());
    REQUIRE(fb.valid);
    if (std::abs(fb.k(0)) > 1e-2) out.feedback_active = true;
    out.mean_E += fb.energy / steps;
    out.max_E = std::max(out.max_E, fb.energy);
    x = model.step(x, r.u_applied);
    REQUIRE(ccm.metric().in_region(x));
  }
  out.final_theta = x(0);
  return out;
}
}  // namespace

TEST_CASE("RMPPI with CCM feedback on the cart pendulum (state-dependent B): the real state tracks the nominal",
          "[rmppi][ccm]") {
  // The certified metric of offline/metrics/cart_pendulum.json (lambda 1.5, B(theta) = (0, -cos(theta) / l))
  // in RMPPI's real rollouts and applied control. Task: balance upright; the nominal starts there,
  // the real state tilted and moving. alpha is tiny, so no candidate is admissible and Algorithm 3
  // keeps the candidate of least free energy. Between re-selections the CCM feedback pulls the real
  // state to the nominal, while RMPPI's exploration noise pushes it; the re-selections move the
  // nominal towards the real state. Checked: the feedback acts, the energy never leaves the tube
  // E_k <= E_0, and the pendulum is balanced. (The decay rate itself is tested on the continuous
  // closed loop in tests/ccm/test_closed_loop.cpp; here the re-selections dominate: the same run
  // without feedback has a mean E only about 5 % higher.)
  using Sys = CartPendulum<double>;
  const auto data =
      ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/cart_pendulum.json", ccm::signature_of<Sys>());
  const ccm::CcmFeedback<Sys, 8> ccm(Sys{}, ccm::to_polynomial_metric<double, 2, 8>(data));
  const CartPendulumRun with = run_cart_pendulum(ccm, FixedFeedback<ccm::CcmFeedback<Sys, 8>>{ccm});
  INFO("E0 " << with.E0 << "; mean E " << with.mean_E << ", max " << with.max_E << ", final theta " << with.final_theta);
  REQUIRE(with.E0 > 1e-3);
  CHECK(with.feedback_active);
  CHECK(with.max_E <= with.E0);
  CHECK(with.mean_E < 0.2 * with.E0);
  CHECK(std::abs(with.final_theta) < 0.05);
}
