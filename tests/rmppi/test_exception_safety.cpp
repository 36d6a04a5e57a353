// Strong exception guarantee of the CPU controllers' step() (controllers.hpp, header comment), and
// the fault-injection outcomes it documents. For MPPI, Tube-MPPI and RMPPI with no feedback, iLQG
// and CCM feedback:
//   - a failing step (non-finite measured state, a model that returns NaN on the nominal trajectory,
//     a failed iLQG gain update, a feedback law that returns NaN) throws with a message, and the
//     full observable state (sequence, nominal state, iteration/noise counter, last_* buffers,
//     propagation, gamma estimate, provider gains) is bit-identical before and after; and the next
//     successful step equals the step of a twin controller that never saw the failing call;
//   - a cost or model that returns NaN on some samples gives the documented safe result: those
//     samples weigh exactly 0 (the same result as a cost of +inf), the step succeeds;
//   - CCM feedback with a one-iteration geodesic budget gives finite controls inside the box.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "rmppi_test_helpers.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

/// The double integrator whose step returns NaN while *poison is set, or (when nan_above > 0)
/// whenever |u_0| exceeds nan_above (only noisy samples reach it: NaN on chosen samples).
struct PoisonModel {
  using Scalar = double;
  using State = State4;
  using Control = Control2;
  static constexpr int kNX = 4, kNU = 2;
  DIModel base = di_model();
  std::shared_ptr<bool> poison = std::make_shared<bool>(false);
  double nan_above = 0;
  State step(const State& x, const Control& u) const {
    if (*poison || (nan_above > 0 && std::abs(u(0)) > nan_above)) return State::Constant(kNaN);
    return base.step(x, u);
  }
  Control control_lower() const { return base.control_lower(); }
  Control control_upper() const { return base.control_upper(); }
};

/// CircleCost whose running cost is `bad` (NaN or +inf) at states with x_3 (speed in y) > above.
struct BadCost {
  CircleCost<double> base{};
  double above = 1e300, bad = kNaN;
  double running(const State4& x, int t) const { return x(3) > above ? bad : base.running(x, t); }
  double terminal(const State4& x) const { return base.terminal(x); }
};

using IlqgP = IlqgTrackingFeedback<DIModel>;
IlqgP ilqg_provider() {
  IlqgP p;
  p.model = di_model();
  p.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  p.R = 0.2 * Mat<double, 2, 2>::Identity();
  p.Qf = p.Q;
  return p;
}

using Ccm = ccm::CcmFeedback<DI, 1>;
Ccm ccm_feedback(int max_iterations = 20) {
  ccm::GeodesicSettings gs;
  gs.max_iterations = max_iterations;
  gs.constant_metric_fast_path = max_iterations >= 20;  // the one-iteration variant really iterates
  return Ccm(DI{}, ccm::published_double_integrator_metric(0.8), gs);
}

// ---- the full observable state ------------------------------------------------------------------

template <class V>
bool same_vectors(const std::vector<V>& a, const std::vector<V>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if constexpr (std::is_arithmetic_v<V>) {
      if (!(a[i] == b[i] || (a[i] != a[i] && b[i] != b[i]))) return false;
    } else {
      if (!(a[i].array() == b[i].array()).all()) return false;
    }
  return true;
}

template <class P>
auto provider_state(const P& p) {
  if constexpr (requires { p.gains.K; }) {
    return std::make_tuple(p.gains.K, p.xs, p.us);
  } else {
    return 0;
  }
}
template <class Ctl>
auto controller_provider_state(Ctl& c) {
  if constexpr (requires { c.provider(); }) {
    return provider_state(c.provider());
  } else {
    return 0;
  }
}

template <class Ctl>
struct Observed {
  std::vector<Control2> U, eps;
  std::vector<double> weights, costs, extra_costs, free_energies;
  std::vector<AugmentedCosts<double>> aug;
  std::vector<State4> candidates;
  State4 x_nom = State4::Zero();
  std::uint64_t iteration = 0;
  double gamma = 0;
  int chosen = -2;
  decltype(controller_provider_state(std::declval<Ctl&>())) provider{};

  explicit Observed(Ctl& c) {
    U = c.control_sequence();
    eps = c.last_noise();
    weights = c.last_weights();
    costs = c.last_costs();
    iteration = c.iteration();
    if constexpr (requires { c.nominal_state(); }) x_nom = c.nominal_state();
    if constexpr (requires { c.last_real_costs(); }) extra_costs = c.last_real_costs();
    if constexpr (requires { c.last_augmented_costs(); }) {
      aug = c.last_augmented_costs();
      candidates = c.last_propagation().candidates;
      free_energies = c.last_propagation().free_energies;
      chosen = c.last_propagation().chosen;
      gamma = c.gamma_estimate();
    }
    provider = controller_provider_state(c);
  }
  bool operator==(const Observed& o) const { return diff(o).empty(); }
  /// The first field that differs ("" when none).
  std::string diff(const Observed& o) const {
    if (!same_vectors(U, o.U)) return "U";
    if (!same_vectors(eps, o.eps)) return "eps";
    if (!same_vectors(weights, o.weights)) return "weights";
    if (!same_vectors(costs, o.costs)) return "costs";
    if (!same_vectors(extra_costs, o.extra_costs)) return "real costs";
    if (!same_vectors(free_energies, o.free_energies)) return "candidate free energies";
    if (!same_vectors(candidates, o.candidates)) return "candidates";
    if (!(x_nom.array() == o.x_nom.array()).all()) return "nominal state";
    if (iteration != o.iteration) return "iteration";
    if (!(gamma == o.gamma)) return "gamma";
    if (chosen != o.chosen) return "chosen";
    if (!equal_rest(o)) return "augmented costs or provider";
    return "";
  }
  bool equal_rest(const Observed& o) const {
    bool aug_same = aug.size() == o.aug.size();
    for (std::size_t i = 0; aug_same && i < aug.size(); ++i)
      aug_same = aug[i].real == o.aug[i].real && aug[i].nominal == o.aug[i].nominal && aug[i].hat == o.aug[i].hat;
    bool provider_same = true;
    if constexpr (!std::is_same_v<decltype(provider), int>) {
      provider_same = same_vectors(std::get<0>(provider), std::get<0>(o.provider)) &&
                      same_vectors(std::get<1>(provider), std::get<1>(o.provider)) &&
                      same_vectors(std::get<2>(provider), std::get<2>(o.provider));
    }
    return same_vectors(U, o.U) && same_vectors(eps, o.eps) && same_vectors(weights, o.weights) &&
           same_vectors(costs, o.costs) && same_vectors(extra_costs, o.extra_costs) &&
           same_vectors(free_energies, o.free_energies) && same_vectors(candidates, o.candidates) && aug_same &&
           (x_nom.array() == o.x_nom.array()).all() && iteration == o.iteration && gamma == o.gamma &&
           chosen == o.chosen && provider_same;
  }
};

template <class R>
bool same_report(const R& a, const R& b) {
  return (a.u_applied.array() == b.u_applied.array()).all() && (a.x_nominal.array() == b.x_nominal.array()).all() &&
         a.free_energy_real == b.free_energy_real && a.free_energy_nominal == b.free_energy_nominal &&
         a.candidate == b.candidate && a.nominal_reset == b.nominal_reset &&
         a.contraction_estimate == b.contraction_estimate && a.step_distance == b.step_distance;
}

/// Runs `warm` steps on both controllers, then `fail(a)` must throw E with a message and leave `a`
/// observably unchanged; afterwards both controllers' next steps must agree exactly.
template <class E, class Ctl, class Fail, class Model>
void check_strong_guarantee(Ctl& a, Ctl& b, const Model& plant, Fail&& fail, int warm = 3) {
  State4 x = state(2.0, 0.0, 0.0, 2.0);
  for (int k = 0; k < warm; ++k) {
    const auto ra = a.step(x);
    const auto rb = b.step(x);
    REQUIRE(same_report(ra, rb));
    x = plant.step(x, ra.u_applied);
    x(2) += 0.05;  // off the nominal, so the feedback and the propagation matter
  }
  const Observed<Ctl> before(a);
  REQUIRE(before.diff(Observed<Ctl>(b)) == "");
  bool threw = false;
  try {
    fail(a, x);
  } catch (const E& e) {
    threw = true;
    CHECK(std::string(e.what()).size() > 20);
    INFO(e.what());
  }
  CHECK(threw);
  CHECK(Observed<Ctl>(a).diff(before) == "");
  for (int k = 0; k < 3; ++k) {
    const auto ra = a.step(x);
    const auto rb = b.step(x);
    CHECK(same_report(ra, rb));
    x = plant.step(x, ra.u_applied);
  }
  CHECK(Observed<Ctl>(a).diff(Observed<Ctl>(b)) == "");
}

Settings<double, 2> small_settings() {
  Settings<double, 2> s = circle_settings();
  s.samples = 48;
  s.horizon = 20;
  return s;
}

}  // namespace

TEST_CASE("strong guarantee: a non-finite measured state throws and changes nothing", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const CircleCost<double> cost;
  const DIModel m = di_model();
  auto nan_step = [](auto& c, State4 x) {
    x(1) = kNaN;
    c.step(x);
  };
  {
    Mppi<DIModel, CircleCost<double>> a(m, cost, s), b(m, cost, s);
    check_strong_guarantee<std::invalid_argument>(a, b, m, nan_step);
    check_strong_guarantee<std::invalid_argument>(a, b, m, [](auto& c, State4 x) {
      x(0) = std::numeric_limits<double>::infinity();
      c.optimize(x);
    });
  }
  {
    TubeMppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s, ilqg_provider()), b(m, cost, s, ilqg_provider());
    check_strong_guarantee<std::invalid_argument>(a, b, m, nan_step);
  }
  {
    Rmppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s, ilqg_provider()), b(m, cost, s, ilqg_provider());
    check_strong_guarantee<std::invalid_argument>(a, b, m, nan_step);
  }
  {
    using P = FixedFeedback<Ccm>;
    Rmppi<DIModel, CircleCost<double>, P> a(m, cost, s, P{ccm_feedback()}), b(m, cost, s, P{ccm_feedback()});
    check_strong_guarantee<std::invalid_argument>(a, b, m, nan_step);
  }
  {
    // The first step (nominal state not yet set) also leaves the controller untouched.
    using P = FixedFeedback<NoFeedback<DIModel>>;
    Rmppi<DIModel, CircleCost<double>, P> a(m, cost, s), b(m, cost, s);
    check_strong_guarantee<std::invalid_argument>(a, b, m, nan_step, 0);
    TubeMppi<DIModel, CircleCost<double>, P> ta(m, cost, s), tb(m, cost, s);
    check_strong_guarantee<std::invalid_argument>(ta, tb, m, nan_step, 0);
  }
}

TEST_CASE("strong guarantee: non-finite control sequences and nominal states are refused", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const DIModel m = di_model();
  Rmppi<DIModel, CircleCost<double>, FixedFeedback<NoFeedback<DIModel>>> a(m, CircleCost<double>{}, s), b(m, CircleCost<double>{}, s);
  auto bad_sequence = [&](auto& c, const State4&) {
    std::vector<Control2> U(static_cast<std::size_t>(s.horizon), Control2::Zero());
    U[7](1) = kNaN;
    c.set_control_sequence(U);
  };
  check_strong_guarantee<std::invalid_argument>(a, b, m, bad_sequence);
  check_strong_guarantee<std::invalid_argument>(a, b, m, [](auto& c, const State4&) { c.set_nominal_state(State4::Constant(kNaN)); });
  check_strong_guarantee<std::invalid_argument>(
      a, b, m, [](auto& c, const State4& x) { (void)c.nominal_state_propagation(State4(x + State4::Constant(kNaN))); });
  Mppi<DIModel, CircleCost<double>> ma(m, CircleCost<double>{}, s), mb(m, CircleCost<double>{}, s);
  check_strong_guarantee<std::invalid_argument>(ma, mb, m, bad_sequence);
}

TEST_CASE("strong guarantee: a model that returns NaN on the nominal trajectory", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const CircleCost<double> cost;
  const DIModel plant = di_model();
  // Each controller gets its own poison flag; `fail` sets it for one call.
  auto poisoned_step = [](auto& c, const State4& x) {
    *c.model().poison = true;
    try {
      c.step(x);
    } catch (...) {
      *c.model().poison = false;
      throw;
    }
    *c.model().poison = false;
  };
  {
    using P = FixedFeedback<NoFeedback<PoisonModel>>;
    TubeMppi<PoisonModel, CircleCost<double>, P> a(PoisonModel{}, cost, s), b(PoisonModel{}, cost, s);
    check_strong_guarantee<std::runtime_error>(a, b, plant, poisoned_step);
  }
  {
    using P = FixedFeedback<NoFeedback<PoisonModel>>;
    Rmppi<PoisonModel, CircleCost<double>, P> a(PoisonModel{}, cost, s), b(PoisonModel{}, cost, s);
    check_strong_guarantee<std::runtime_error>(a, b, plant, poisoned_step);
  }
  {
    // MPPI uses the model only inside rollouts (all diverged: uniform weights, a finite update)
    // and for Lemma 3's D_F at the measured state, which is then NaN: the step throws.
    Mppi<PoisonModel, CircleCost<double>> a(PoisonModel{}, cost, s), b(PoisonModel{}, cost, s);
    check_strong_guarantee<std::runtime_error>(a, b, plant, poisoned_step);
  }
}

TEST_CASE("strong guarantee: a failed iLQG gain update", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const CircleCost<double> cost;
  const DIModel m = di_model();
  // R = -I: Quu = R + B^T P B is not positive definite, compute_tracking_gains throws.
  auto failing_gains = [](auto& c, const State4& x) {
    const auto R = c.provider().R;
    c.provider().R = -Mat<double, 2, 2>::Identity();
    try {
      c.step(x);
    } catch (...) {
      c.provider().R = R;
      throw;
    }
    c.provider().R = R;
  };
  {
    TubeMppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s, ilqg_provider()), b(m, cost, s, ilqg_provider());
    check_strong_guarantee<std::runtime_error>(a, b, m, failing_gains);
  }
  {
    Rmppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s, ilqg_provider()), b(m, cost, s, ilqg_provider());
    check_strong_guarantee<std::runtime_error>(a, b, m, failing_gains);
  }
}

TEST_CASE("strong guarantee: a feedback law that returns NaN", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const CircleCost<double> cost;
  const DIModel m = di_model();
  auto nan_gains = [](auto& c, const State4& x) {
    const auto saved = c.provider().gains;
    for (auto& K : c.provider().gains) K(0, 0) = kNaN;
    try {
      c.step(x);
    } catch (...) {
      c.provider().gains = saved;
      throw;
    }
    c.provider().gains = saved;
  };
  {
    TubeMppi<DIModel, CircleCost<double>, ConstantGains> a(m, cost, s, ConstantGains(4, 3, s.horizon)),
        b(m, cost, s, ConstantGains(4, 3, s.horizon));
    check_strong_guarantee<std::runtime_error>(a, b, m, nan_gains);
  }
  {
    Rmppi<DIModel, CircleCost<double>, ConstantGains> a(m, cost, s, ConstantGains(4, 3, s.horizon)),
        b(m, cost, s, ConstantGains(4, 3, s.horizon));
    check_strong_guarantee<std::runtime_error>(a, b, m, nan_gains);
  }
}

TEST_CASE("fault injection: a cost that is NaN on some samples weighs them 0 (as +inf would)", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const DIModel m = di_model();
  BadCost nan_cost, inf_cost;
  nan_cost.above = inf_cost.above = 2.1;  // from vy = 2: some noisy rollouts exceed it, not all
  inf_cost.bad = std::numeric_limits<double>::infinity();
  const State4 x = state(2.0, 0.0, 0.0, 2.0);
  Mppi<DIModel, BadCost> a(m, nan_cost, s), b(m, inf_cost, s), clean(m, BadCost{}, s);
  for (int k = 0; k < 5; ++k) {
    const auto ra = a.step(x), rb = b.step(x);
    clean.step(x);
    REQUIRE(ra.u_applied.allFinite());
    CHECK(same_report(ra, rb));
    CHECK(same_vectors(a.last_weights(), b.last_weights()));
    int poisoned = 0;
    for (std::size_t n = 0; n < a.last_costs().size(); ++n) {
      if (std::isnan(a.last_costs()[n])) {
        ++poisoned;
        CHECK(a.last_weights()[n] == 0.0);
      } else {
        CHECK(a.last_weights()[n] > 0.0);
      }
    }
    CHECK(poisoned > 0);
    CHECK(poisoned < s.samples);
    if (k == 4) CHECK_FALSE(same_vectors(a.control_sequence(), clean.control_sequence()));
  }
  // Every sample NaN: uniform weights, a finite step.
  BadCost all_nan;
  all_nan.above = -1e300;
  Rmppi<DIModel, BadCost, FixedFeedback<NoFeedback<DIModel>>> r(m, all_nan, s);
  for (int k = 0; k < 3; ++k) {
    const auto rr = r.step(x);
    CHECK(rr.u_applied.allFinite());
    for (double w : r.last_weights()) CHECK(w == Approx(1.0 / s.samples));
  }
}

TEST_CASE("fault injection: a model that is NaN on some samples", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  PoisonModel pm;
  pm.nan_above = 1.6;  // |u_0| > 1.6: reached by some noisy samples, never by U (near 0 here)
  const State4 x = state(2.0, 0.0, 0.0, 2.0);
  TubeMppi<PoisonModel, CircleCost<double>, FixedFeedback<NoFeedback<PoisonModel>>> tube(pm, CircleCost<double>{}, s);
  const auto r = tube.step(x);
  CHECK(r.u_applied.allFinite());
  int poisoned = 0;
  for (std::size_t n = 0; n < tube.last_costs().size(); ++n)
    if (!std::isfinite(tube.last_costs()[n])) {
      ++poisoned;
      CHECK(tube.last_weights()[n] == 0.0);
    }
  CHECK(poisoned > 0);
  CHECK(poisoned < s.samples);
}

TEST_CASE("fault injection: CCM feedback with a one-iteration geodesic budget gives finite controls", "[rmppi][exception_safety]") {
  const auto s = small_settings();
  const DIModel m = di_model();
  using P = FixedFeedback<Ccm>;
  const Ccm fb = ccm_feedback(1);
  // (The double integrator's published metric is constant, so one Newton iteration from the
  // straight line may already converge; non-convergence on a state-dependent metric is tested with
  // `ccmkit geodesic --max-iterations 1` in tests/offline/test_faults.cpp.)
  const auto direct = fb.compute(state(2.0, 0.0, 0.0, 2.0), state(2.5, -0.3, 0.4, 1.2), Control2::Zero());
  CHECK(direct.k.allFinite());
  Rmppi<DIModel, CircleCost<double>, P> r(m, CircleCost<double>{}, s, P{fb});
  State4 x = state(2.0, 0.0, 0.0, 2.0);
  r.set_nominal_state(state(2.5, -0.3, 0.4, 1.2));
  for (int k = 0; k < 10; ++k) {
    const auto rep = r.step(x);
    REQUIRE(rep.u_applied.allFinite());
    CHECK((rep.u_applied.cwiseAbs().array() <= 5.0).all());
    x = m.step(x, rep.u_applied);
  }
}

TEST_CASE("settings changed between steps: refused ones change nothing, accepted ones take effect", "[rmppi][settings]") {
  using Catch::Matchers::Contains;
  const auto s = small_settings();
  const CircleCost<double> cost;
  const DIModel m = di_model();
  using P = FixedFeedback<NoFeedback<DIModel>>;
  auto bad_lambda = [](auto& c, State4) {
    auto t = c.settings();
    t.lambda = -1;
    c.set_settings(t);
  };
  auto bad_box = [](auto& c, State4) {  // valid on its own, but outside the model's control box
    auto t = c.settings();
    t.control_lower = Control2::Constant(50);
    t.control_upper = Control2::Constant(60);
    c.set_settings(t);
  };
  {
    Mppi<DIModel, CircleCost<double>> a(m, cost, s), b(m, cost, s);
    check_strong_guarantee<std::invalid_argument>(a, b, m, bad_lambda);
    check_strong_guarantee<std::invalid_argument>(a, b, m, bad_box);
  }
  {
    TubeMppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s, ilqg_provider()), b(m, cost, s, ilqg_provider());
    check_strong_guarantee<std::invalid_argument>(a, b, m, bad_lambda);
    check_strong_guarantee<std::invalid_argument>(a, b, m, [](auto& c, State4) {
      auto t = c.settings();
      t.alpha = 0;
      c.set_settings(t);
    });
  }
  {
    Rmppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s, ilqg_provider()), b(m, cost, s, ilqg_provider());
    check_strong_guarantee<std::invalid_argument>(a, b, m, bad_box);
    check_strong_guarantee<std::invalid_argument>(a, b, m, [](auto& c, State4) {
      auto t = c.settings();
      t.candidates = 4;
      c.set_settings(t);
    });
  }
  // Accepted at iteration 0: the controller then runs exactly as one constructed with the new
  // settings (every field differs from the old ones, sizes and seed included).
  Settings<double, 2> s2 = s;
  s2.samples = 40;
  s2.horizon = 14;
  s2.lambda = 0.6;
  s2.sigma << 1.4, 0.2, 0.2, 0.8;
  s2.beta = 0.25;
  s2.alpha = 30;
  s2.candidates = 5;
  s2.candidate_samples = 12;
  s2.control_lower = Control2::Constant(-3);
  s2.control_upper = Control2::Constant(3.5);
  s2.shift_fill = Control2(0.5, -0.25);
  s2.seed = 99;
  s2.threads = 2;
  auto same_run = [&](auto& a, auto& b) {
    State4 x = state(2.0, 0.0, 0.0, 2.0);
    for (int k = 0; k < 5; ++k) {
      const auto ra = a.step(x);
      const auto rb = b.step(x);
      REQUIRE(same_report(ra, rb));
      x = m.step(x, ra.u_applied);
      x(2) += 0.05;
    }
    CHECK(Observed<std::decay_t<decltype(a)>>(a).diff(Observed<std::decay_t<decltype(b)>>(b)) == "");
  };
  {
    Mppi<DIModel, CircleCost<double>> a(m, cost, s2), b(m, cost, s);
    b.set_settings(s2);
    CHECK(b.settings().seed == 99);
    same_run(a, b);
  }
  {
    TubeMppi<DIModel, CircleCost<double>, IlqgP> a(m, cost, s2, ilqg_provider()), b(m, cost, s, ilqg_provider());
    b.set_settings(s2);
    CHECK(b.settings().alpha == 30);
    same_run(a, b);
  }
  {
    Rmppi<DIModel, CircleCost<double>, P> a(m, cost, s2), b(m, cost, s);
    b.set_settings(s2);
    CHECK(b.settings().candidates == 5);
    same_run(a, b);
  }
  // Mid-run: a longer horizon keeps U and appends the fill; a shorter one cuts U; the next steps
  // use the new sizes.
  Rmppi<DIModel, CircleCost<double>, IlqgP> r(m, cost, s, ilqg_provider());
  State4 x = state(2.0, 0.0, 0.0, 2.0);
  for (int k = 0; k < 3; ++k) x = m.step(x, r.step(x).u_applied);
  const std::vector<Control2> U = r.control_sequence();
  auto longer = r.settings();
  longer.horizon = s.horizon + 6;
  longer.samples = 32;
  longer.shift_fill = Control2(0.25, 0.5);
  r.set_settings(longer);
  REQUIRE(r.control_sequence().size() == static_cast<std::size_t>(longer.horizon));
  for (int t = 0; t < longer.horizon; ++t)
    CHECK((r.control_sequence()[static_cast<std::size_t>(t)].array() ==
           (t < s.horizon ? U[static_cast<std::size_t>(t)] : longer.shift_fill).array())
              .all());
  CHECK(r.last_weights().empty());  // the previous step's buffers described the old sizes
  CHECK(r.last_noise().size() == static_cast<std::size_t>(longer.horizon * longer.samples));
  const auto rep = r.step(x);
  CHECK(rep.horizon == longer.horizon);
  CHECK(r.last_weights().size() == 32);
  CHECK(rep.u_applied.allFinite());
  auto shorter = r.settings();
  shorter.horizon = 5;
  r.set_settings(shorter);
  CHECK(r.control_sequence().size() == 5);
  CHECK(r.step(x).u_applied.allFinite());
}
