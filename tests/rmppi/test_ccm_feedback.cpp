// RMPPI with CCM feedback (ccm module) on the double integrator: the feedback plugs in through
// FixedFeedback, real rollouts carry it, Lemma 3 uses gamma = exp(-lambda dt) and c = sqrt(cond(M)).
#include <catch2/catch.hpp>

#include "ccmkit/ccm/ccm_feedback.hpp"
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
