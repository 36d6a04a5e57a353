// libFuzzer harness: settings validation of every CPU controller. Random Settings (every field,
// including NaN/inf/negative values) go through validate() of the algorithm's settings, the float
// cast, the Lemma 3 diagnostics, and the constructors of MPPI, Tube-MPPI (iLQG feedback with random
// Q, R, Qf) and RMPPI (CCM feedback with a random contraction rate and random geodesic settings);
// when construction succeeds, one step runs, the settings are changed (set_settings, random sizes)
// and a second step runs.
// Contract: invalid settings throw std::invalid_argument (iLQG: a failed gain update may throw
// std::runtime_error, documented in controllers.hpp); a successful step returns a finite control
// inside the control box. Sample counts, horizons and geodesic sizes are bounded (the smallest
// ranges that still cross every validation limit) so that one execution stays short: libFuzzer
// needs 10^6 of them.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/costs.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "fuzz_input.hpp"

namespace {
using namespace ccmkit;
using namespace ccmkit::rmppi;
using DI = DoubleIntegrator<double>;
using Model = DiscretizedSystem<DI, ForwardEuler>;
using S2 = Settings<double, 2>;
using Ccm = ccm::CcmFeedback<DI, 1>;

template <class R, class Set>
void check_report(const R& r, const Set& s, const Model& m) {
  const Vec<double, 2> lo = s.control_lower.cwiseMax(m.control_lower());
  const Vec<double, 2> hi = s.control_upper.cwiseMin(m.control_upper());
  if (!r.u_applied.allFinite()) __builtin_trap();
  for (int i = 0; i < 2; ++i)
    if (r.u_applied(i) < lo(i) || r.u_applied(i) > hi(i)) __builtin_trap();
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  fuzz::FuzzInput in(data, size);
  S2 s;
  s.samples = static_cast<int>(in.range(-2, 16));
  s.horizon = static_cast<int>(in.range(-1, 8));
  s.lambda = in.real(4.0);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c) s.sigma(r, c) = in.real();
  if (in.byte() & 1) s.sigma = 0.5 * (s.sigma + s.sigma.transpose()).eval();
  s.beta = in.real(0.5);
  s.alpha = in.real(100.0);
  s.candidates = static_cast<int>(in.range(-1, 5));
  s.candidate_samples = static_cast<int>(in.range(-1, 4));
  for (int i = 0; i < 2; ++i) {
    s.control_lower(i) = in.real(5.0);
    s.control_upper(i) = in.real(5.0);
    s.shift_fill(i) = in.real();
  }
  s.seed = in.raw<std::uint64_t>();
  s.threads = static_cast<int>(in.range(-1, 2));
  s.lemma3.lipschitz_running = in.real();
  s.lemma3.lipschitz_terminal = in.real();
  s.lemma3.gamma = in.real();
  s.lemma3.tracking_constant = in.real(4.0);
  s.lemma3.mc_error_bound = in.real();
  s.lemma3.mc_error_sigmas = in.real();
  s.lemma3.disturbance_bound = in.real();
  const int which = in.byte() % 3;
  Vec<double, 4> x0;
  for (int i = 0; i < 4; ++i) x0(i) = in.real(3.0);

  const int horizon2 = static_cast<int>(in.range(-1, 8)), samples2 = static_cast<int>(in.range(-2, 16));
  bool valid = true;
  try {
    if (which == 0) validate(s.mppi());
    if (which == 1) validate(s.tube_mppi());
    if (which == 2) validate(s.rmppi());
  } catch (const std::invalid_argument&) {
    valid = false;
  }
  bool lemma3_valid = true;
  try {
    validate(s.lemma3);
  } catch (const std::invalid_argument&) {
    lemma3_valid = false;
  }
  // The diagnostics refuse exactly what validate refuses.
  try {
    const Lemma3Diagnostics<double> d(s.lemma3);
    if (!lemma3_valid) __builtin_trap();
  } catch (const std::invalid_argument&) {
    if (lemma3_valid) __builtin_trap();
  }
  try {
    validate(scalar_cast<float>(s));
  } catch (const std::invalid_argument&) {
  }
  Model m;
  m.dt = 0.05;
  const CircleCost<double> cost;
  // After a successful step: Lemma 3's terms of the report (when the inputs are valid; MPPI is
  // compared with the bundle's alpha), then new sizes through set_settings and another step.
  auto evaluate = [&](const auto& report) {
    if (!lemma3_valid) return;
    Lemma3Settings<double> l = s.lemma3;
    if (std::isnan(l.alpha) && std::isnan(report.alpha)) l.alpha = s.alpha;
    try {
      (void)lemma3_terms(l, report);
    } catch (const std::invalid_argument&) {  // a non-finite alpha of the bundle
    }
  };
  auto resize_and_step = [&](auto& c, const Vec<double, 4>& x) {
    auto s2 = c.settings();
    s2.horizon = horizon2;
    s2.samples = samples2;
    bool ok = true;
    try {
      c.set_settings(s2);
    } catch (const std::invalid_argument&) {
      ok = false;
      if (c.settings().horizon == s2.horizon && s2.horizon != s.horizon) __builtin_trap();  // refused, yet applied
    }
    if (ok && static_cast<int>(c.control_sequence().size()) != horizon2) __builtin_trap();
    const auto r = c.step(x);
    check_report(r, s, m);
    evaluate(r);
  };
  try {
    if (which == 0) {
      Mppi<Model, CircleCost<double>> c(m, cost, s);
      if (!valid) __builtin_trap();  // the constructor validated what validate() refused
      const auto r = c.step(x0);
      check_report(r, s, m);
      evaluate(r);
      resize_and_step(c, x0);
    } else if (which == 1) {
      IlqgTrackingFeedback<Model> fb;
      fb.model = m;
      fb.Q = Vec<double, 4>(in.real(10.0), in.real(10.0), in.real(), in.real()).asDiagonal();
      fb.R = Vec<double, 2>(in.real(), in.real()).asDiagonal();
      fb.Qf = fb.Q;
      TubeMppi<Model, CircleCost<double>, IlqgTrackingFeedback<Model>> c(m, cost, s, fb);
      if (!valid) __builtin_trap();
      try {
        const auto r = c.step(x0);
        check_report(r, s, m);
        evaluate(r);
        resize_and_step(c, x0);
      } catch (const std::runtime_error&) {  // failed gain update or a non-finite result: documented
      }
    } else {
      ccm::GeodesicSettings gs;
      gs.degree = static_cast<int>(in.range(0, 6));
      gs.nodes = static_cast<int>(in.range(0, 13));  // crosses MaxNodes = 12
      gs.max_iterations = static_cast<int>(in.range(-1, 10));
      ccm::CcmFeedbackSettings cs;
      cs.lambda = in.real();
      cs.law = (in.byte() & 1) ? ccm::CcmLaw::MinNorm : ccm::CcmLaw::Integral;
      cs.saturate = (in.byte() & 1) != 0;
      const Ccm fb(DI{}, ccm::published_double_integrator_metric(0.8), gs, cs);
      Rmppi<Model, CircleCost<double>, FixedFeedback<Ccm>> c(m, cost, s, FixedFeedback<Ccm>{fb});
      if (!valid) __builtin_trap();
      const auto r = c.step(x0);
      check_report(r, s, m);
      evaluate(r);
      resize_and_step(c, Vec<double, 4>(x0 * 0.9));
    }
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {  // a non-finite result (e.g. a state overflowing to inf): documented
  }
  return 0;
}
