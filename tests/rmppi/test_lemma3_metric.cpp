// Lemma 3 in the contraction metric (docs/lemma3.md) and the pieces of every form of the bound:
//  - the metric-form inequality F(x_0) <= F(x*_0) + (L_phi^W gamma^T + L_q^W sum_{t=1}^T gamma^t) d_M + G_LR
//    per rollout and for the free energies, under the CCM law (double integrator with a published
//    constant metric; Manchester-3 with the committed metric), over random seeds, costs and states,
//    and its mutations (the square root of L^W dropped, M in place of W) violate it on some case;
//  - the same inside RMPPI's own rollouts (Manchester-3, noise of standard deviation 2): contraction
//    in the metric along the rollouts, the per-rollout cost gap, the controller's free energies with
//    the likelihood-ratio gap, each tight enough that a mutation fails it (docs/lemma3.md lists them);
//  - E_M^V: the 99% bootstrap error's coverage over independent seeds, checked statistically;
//  - the helpers (largest singular value, sampled rate, analytic L^W, geodesic distance,
//    lemma3_bound equal to lemma3_terms, the growth factor's sum in closed form).
#include <catch2/catch.hpp>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "ccmkit/rmppi/lemma3_metric.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "rmppi_test_helpers.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed Manchester-3 metric is read from the source tree)"
#endif

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

namespace {

// q(x) = w a^T x (linear, gradient w a everywhere) or 1/2 (x - r)^T Q (x - r); phi = terminal_weight q.
template <int N>
struct TestCost {
  bool linear = true;
  Vec<double, N> a = Vec<double, N>::Zero();
  Mat<double, N, N> Q = Mat<double, N, N>::Identity();
  double terminal_weight = 1;
  double q(const Vec<double, N>& x) const { return linear ? a.dot(x) : 0.5 * x.dot(Q * x); }
  double running(const Vec<double, N>& x, int) const { return q(x); }
  double terminal(const Vec<double, N>& x) const { return terminal_weight * q(x); }
};

// Per-trial outcome: the largest ratio (real - nominal state cost) / delta_1 over the rollouts for
// the correct constants and each mutation, and the free-energy check.
struct Outcome {
  double worst_ratio = 0, worst_ratio_no_sqrt = 0, worst_ratio_swapped = 0;
  bool free_energy_holds = true;
};

// Runs `samples` augmented rollouts of RMPPI's sampler with the CCM law from x0 (real) and xn0
// (nominal) and compares per rollout S(V, x_0) - S(V, x*_0) (state costs; the likelihood terms are
// not shared: the free-energy check adds the measured gap G_LR) with the metric-form delta_1 for
// L^W = lw and its mutations.
template <class Model, class Cost, class Fb>
Outcome check_metric_form(const Model& model, const Cost& cost, const Fb& fb, const Settings<double, Model::kNU>& s,
                          const typename Model::State& x0, const typename Model::State& xn0, double lw, double lw_no_sqrt,
                          double lw_swapped, double gamma, double d_metric, std::mt19937_64& rng) {
  std::normal_distribution<double> G(0.0, 1.0);
  const auto c = detail::make_constants(model, s);
  std::vector<typename Model::Control> U(static_cast<std::size_t>(s.horizon));
  for (auto& u : U)
    for (int i = 0; i < Model::kNU; ++i) u(i) = 0.3 * G(rng);
  const double tw = cost.terminal_weight;
  const double growth = lemma3_growth_factor(tw * lw, lw, gamma, s.horizon);
  const double growth_no_sqrt = lemma3_growth_factor(tw * lw_no_sqrt, lw_no_sqrt, gamma, s.horizon);
  const double growth_swapped = lemma3_growth_factor(tw * lw_swapped, lw_swapped, gamma, s.horizon);
  Outcome o;
  std::vector<double> real(static_cast<std::size_t>(s.samples)), nominal(real.size()), gaps(real.size());
  for (int n = 0; n < s.samples; ++n) {
    const auto r = augmented_rollout(model, cost, fb, c, x0, xn0, U.data(), s.horizon, n, nullptr);
    const double gap = r.real_state - r.nominal_state;
    o.worst_ratio = std::max(o.worst_ratio, gap / (growth * d_metric));
    o.worst_ratio_no_sqrt = std::max(o.worst_ratio_no_sqrt, gap / (growth_no_sqrt * d_metric));
    o.worst_ratio_swapped = std::max(o.worst_ratio_swapped, gap / (growth_swapped * d_metric));
    // The totals the controllers weigh: S^real with the likelihood ratio of the mean u + k, the
    // nominal open-loop cost with that of u (not rebuilt with a shared term).
    real[static_cast<std::size_t>(n)] = r.real;
    nominal[static_cast<std::size_t>(n)] = r.nominal_open_loop;
    gaps[static_cast<std::size_t>(n)] = r.likelihood_ratio_gap;
  }
  const double F_real = free_energy(real.data(), s.samples, s.lambda).value;
  const double F_nom = free_energy(nominal.data(), s.samples, s.lambda).value;
  const double g_lr = weighted_likelihood_ratio_gap(nominal.data(), gaps.data(), s.samples, s.lambda);
  o.free_energy_holds = F_real <= F_nom + growth * d_metric + g_lr + 1e-9 * (1 + std::abs(F_real));
  return o;
}

// x+ = x + dt u (Jacobians A = I, B = dt I).
struct LinearTestModel {
  using Scalar = double;
  static constexpr int kNX = 2, kNU = 2;
  using State = Vec<double, kNX>;
  using Control = Vec<double, kNU>;
  struct J {
    Mat<double, kNX, kNX> A;
    Mat<double, kNX, kNU> B;
  };
  double dt = 0.1;
  J jacobians(const State&, const Control&) const { return {Mat<double, 2, 2>::Identity(), dt * Mat<double, 2, 2>::Identity()}; }
};

Settings<double, 2> unbounded_settings2() {
  Settings<double, 2> s;
  s.samples = 24;
  s.sigma = 0.2 * Mat<double, 2, 2>::Identity();
  s.control_lower = Vec<double, 2>::Constant(-1e6);
  s.control_upper = Vec<double, 2>::Constant(1e6);
  return s;
}

}  // namespace

TEST_CASE("Lemma 3 metric form under exact contraction: double integrator, certified constant metric, CCM law",
          "[rmppi][lemma3][metric]") {
  const auto metric = ccm::published_double_integrator_metric(0.8);
  const ccm::CcmFeedback<DI, 1> ccm(DI{}, metric, {}, [] {
    ccm::CcmFeedbackSettings f;
    f.saturate = false;
    return f;
  }());
  DIModel model = di_model(0.01);
  const Mat<double, 4, 4> W = metric.W(State4(State4::Zero()));
  const Mat<double, 4, 4> M = W.inverse();
  const auto ci = ccm_metric_contraction_inputs(double(metric.lambda), model.dt);
  CHECK(ci.tracking_constant == 1.0);
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> G(0.0, 1.0);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  int violations_no_sqrt = 0, violations_swapped = 0;
  double worst = 0;
  for (int trial = 0; trial < 40; ++trial) {
    Settings<double, 2> s = unbounded_settings2();
    s.horizon = 2 + static_cast<int>(10 * U01(rng));
    s.lambda = 0.1 + 2 * U01(rng);
    s.seed = static_cast<std::uint64_t>(trial);
    TestCost<4> cost;
    cost.linear = true;
    cost.terminal_weight = 2 * U01(rng);
    // |a| small enough that a^T W a < 1: dropping the square root then shrinks L^W.
    cost.a = State4(G(rng), G(rng), G(rng), G(rng)).normalized() * (0.05 + 0.3 * U01(rng));
    const double lw = std::sqrt(cost.a.dot(W * cost.a));  // exact L^W of a linear cost, constant W
    REQUIRE(quadratic_cost_metric_lipschitz<double, 4>(Mat<double, 4, 4>::Zero(), State4::Zero(), W, State4::Constant(-1),
                                                       State4::Constant(1)) == 0.0);
    const State4 xn0(2 * G(rng), 2 * G(rng), G(rng), G(rng));
    // Half the trials start along W a, the direction where Cauchy-Schwarz is an equality.
    State4 e0 = trial % 2 == 0 ? State4(W * cost.a) : State4(G(rng), G(rng), G(rng), G(rng));
    e0 *= (0.05 + 0.5 * U01(rng)) / e0.norm();
    const State4 x0 = xn0 + e0;
    const double d_metric = geodesic_distance_upper(metric, ccm.solver(), xn0, x0);
    REQUIRE(d_metric == Approx(std::sqrt(e0.dot(M * e0))).epsilon(1e-9));  // constant metric: exact
    const Outcome o = check_metric_form(model, cost, ccm, s, x0, xn0, lw, lw * lw, std::sqrt(cost.a.dot(M * cost.a)), ci.gamma,
                                        d_metric, rng);
    INFO("trial " << trial << " T " << s.horizon << " worst ratio " << o.worst_ratio);
    REQUIRE(o.worst_ratio <= 1.0 + 1e-9);
    REQUIRE(o.free_energy_holds);
    worst = std::max(worst, o.worst_ratio);
    violations_no_sqrt += o.worst_ratio_no_sqrt > 1 ? 1 : 0;
    violations_swapped += o.worst_ratio_swapped > 1 ? 1 : 0;
  }
  INFO("largest gap / bound " << worst << "; mutations violating: no sqrt " << violations_no_sqrt << ", W<->M "
                              << violations_swapped);
  CHECK(worst > 0.5);                // the bound is tight along W a (not vacuous)
  CHECK(violations_no_sqrt > 0);     // L^W = grad^T W grad (square root dropped) fails somewhere
  CHECK(violations_swapped > 0);     // sqrt(grad^T M grad) (W and M swapped) fails somewhere
}

TEST_CASE("Lemma 3 metric form under the CCM law: Manchester-3 with the committed metric", "[rmppi][lemma3][metric]") {
  using Sys = Manchester3<double>;
  using Model = DiscretizedSystem<Sys, RungeKutta4>;
  const auto metric = ccm::to_polynomial_metric<double, 3, 8>(
      ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json", ccm::signature_of<Sys>()));
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  const ccm::CcmFeedback<Sys, 8> ccm(Sys{}, metric, {}, fs);
  Model model;
  model.dt = 0.02;
  const auto ci = ccm_metric_contraction_inputs(double(metric.lambda), model.dt);
  // The rollouts stay in |x_i| <= 4 (checked below through the sampled cost box): L^W over it.
  const Vec<double, 3> lo = Vec<double, 3>::Constant(-4), hi = -lo;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> G(0.0, 1.0);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  int violations_no_sqrt = 0;
  double worst = 0;
  for (int trial = 0; trial < 16; ++trial) {
    Settings<double, 1> s;
    s.samples = 12;
    s.horizon = 2 + static_cast<int>(6 * U01(rng));
    s.lambda = 0.2 + U01(rng);
    s.sigma = 0.05 * Mat<double, 1, 1>::Identity();
    s.control_lower = Vec<double, 1>::Constant(-1e6);
    s.control_upper = Vec<double, 1>::Constant(1e6);
    s.seed = static_cast<std::uint64_t>(100 + trial);
    TestCost<3> cost;
    cost.linear = false;
    const double scale = 0.002 + 0.01 * U01(rng);  // small: L^W < 1, so the square root matters
    cost.Q = scale * Vec<double, 3>(0.5 + U01(rng), 0.5 + U01(rng), 0.5 + U01(rng)).asDiagonal();
    cost.terminal_weight = U01(rng);
    const auto lw = sampled_metric_lipschitz(
        [&](const Vec<double, 3>& x) { return Vec<double, 3>(cost.Q * x); }, metric, lo, hi, cost.Q.diagonal().maxCoeff() * std::sqrt(48.0),
        2000, static_cast<std::uint64_t>(trial), 0.1);
    REQUIRE(lw.sampled_max <= lw.certified * (1 + 1e-12));
    const Vec<double, 3> xn0(U01(rng) * 2 - 1, U01(rng) * 2 - 1, U01(rng) * 2 - 1);
    // Along W(x*) grad q(x*) (locally tight) or random.
    Vec<double, 3> e0 = trial % 2 == 0 ? Vec<double, 3>(metric.W(xn0) * cost.Q * xn0) : Vec<double, 3>(G(rng), G(rng), G(rng));
    if (!(e0.norm() > 1e-9)) e0 = Vec<double, 3>(1, 0, 0);
    e0 *= (0.1 + 0.4 * U01(rng)) / e0.norm();
    const Vec<double, 3> x0 = xn0 + e0;
    const double d_metric = geodesic_distance_upper(metric, ccm.solver(), xn0, x0);
    REQUIRE(d_metric <= e0.norm() / std::sqrt(double(metric.w_lower)) * (1 + 1e-12));
    const Outcome o = check_metric_form(model, cost, ccm, s, x0, xn0, lw.value, lw.value * lw.value, lw.value, ci.gamma, d_metric, rng);
    INFO("trial " << trial << " worst ratio " << o.worst_ratio << " L^W " << lw.value);
    REQUIRE(o.worst_ratio <= 1.0 + 1e-9);
    REQUIRE(o.free_energy_holds);
    worst = std::max(worst, o.worst_ratio);
    violations_no_sqrt += o.worst_ratio_no_sqrt > 1 ? 1 : 0;
  }
  INFO("largest gap / bound " << worst << "; violations with the square root dropped: " << violations_no_sqrt);
  CHECK(violations_no_sqrt > 0);
}

namespace {

// A law that records the (x_t, x*_t) it is evaluated at inside the rollouts (the 5-argument call of
// evaluate_feedback, sampling.hpp) and forwards to `fb`. With one thread the controller's rollouts
// run in sample order, so entry n T + t is rollout n's step t.
template <class FB, int NX, int NU>
struct RecordingFeedback {
  using RolloutState = typename FB::RolloutState;
  FB fb;
  std::vector<std::pair<Vec<double, NX>, Vec<double, NX>>>* log = nullptr;
  Vec<double, NU> operator()(int t, const Vec<double, NX>& x, const Vec<double, NX>& xn, const Vec<double, NU>& u,
                             RolloutState& st) const {
    log->emplace_back(x, xn);
    return fb(t, x, xn, u, st);
  }
  Vec<double, NU> operator()(int t, const Vec<double, NX>& x, const Vec<double, NX>& xn, const Vec<double, NU>& u) const {
    return fb(t, x, xn, u);
  }
};

}  // namespace

// Lemma 3 inside RMPPI's own rollouts, where the guarantee is used: Manchester-3 (state-dependent
// metric) with the committed metric, RK4 at dt = 0.05, T = 30 (lambda T dt = 0.75: gamma^T = 0.47,
// so contraction and its absence are far apart), sampling noise of standard deviation 2 (so the
// nominal control u* = U_t + eps_t matters), the controller's own rollout costs and free energies,
// and L^W over the box the rollouts actually visit. Checked per trial (x, x* apart, set with
// set_nominal_state):
//  (a) contraction in the rollouts: d_M(x_t, x*_t) <= gamma^t d_M(x_0, x*_0) (1 + 2%, the
//      discrete-time slack measured below), and tight at t = T - 1 (ratio >= 0.8 somewhere);
//  (b) per rollout, S_state(x_0) - S_state(x*_0) <= (L_phi^W gamma^T + L_q^W sum_{t=1}^T gamma^t) d_M;
//  (c) the free energies: F_MC(x) - F_MC(x*) <= sum_n w*_n (state gap_n) + G_LR (Jensen, exact) and
//      <= growth d_M + G_LR; and the likelihood-ratio gap is needed on some trial.
// Each fails under a mutation (run by hand, docs/lemma3.md "Mutations"): gamma = 1 fails (a)'s
// tightness, L^W / 4 fails (b), u* = U_t (the old rollout) fails (a), the real cost rebuilt with the
// nominal's likelihood-ratio term fails (c)'s "needed".
TEST_CASE("Lemma 3 in RMPPI's own rollouts: Manchester-3, CCM feedback, noise that matters", "[rmppi][lemma3][metric]") {
  using Sys = Manchester3<double>;
  using Model = DiscretizedSystem<Sys, RungeKutta4>;
  using X = Vec<double, 3>;
  const auto metric = ccm::to_polynomial_metric<double, 3, 8>(
      ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json", ccm::signature_of<Sys>()));
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  using Ccm = ccm::CcmFeedback<Sys, 8>;
  const Ccm law(Sys{}, metric, {}, fs);
  Model model;
  model.dt = 0.05;
  // CCMKIT_LEMMA3_MUTATION=gamma_one or lw_quarter runs this test with that mutation of its constants,
  // to see it fail (docs/lemma3.md, "Mutations").
  const char* mutation_env = std::getenv("CCMKIT_LEMMA3_MUTATION");
  const std::string mutation = mutation_env ? mutation_env : "";
  const double gamma = mutation == "gamma_one" ? 1.0 : ccm_metric_contraction_inputs(double(metric.lambda), model.dt).gamma;
  // A linear cost q = a^T x (phi = q): its gradient is the same everywhere, so L^W = sup sqrt(a^T W a)
  // varies only with W over the box, and the bound is tight along W a.
  TestCost<3> cost;
  cost.linear = true;
  cost.a = X(1.0, -0.5, 0.25);
  cost.terminal_weight = 1.0;
  RmppiSettings<double, 1> s;
  s.samples = 24;
  s.horizon = 30;
  s.lambda = 1.0;
  s.beta = 0.0;
  s.sigma = 4.0 * Mat<double, 1, 1>::Identity();  // eps_t standard deviation 2
  s.control_lower = Vec<double, 1>::Constant(-1e6);
  s.control_upper = Vec<double, 1>::Constant(1e6);
  s.alpha = 1e12;
  s.candidate_samples = 4;
  s.threads = 1;
  std::vector<std::pair<X, X>> log;
  using Rec = RecordingFeedback<Ccm, 3, 1>;
  std::mt19937_64 rng(31);
  std::normal_distribution<double> G(0.0, 1.0);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  double worst_contraction = 0, tightest_final = 0, worst_gap = 0;
  int lr_needed = 0;
  const int trials = 6;
  for (int trial = 0; trial < trials; ++trial) {
    s.seed = static_cast<std::uint64_t>(40 + trial);
    log.clear();
    Rmppi<Model, TestCost<3>, FixedFeedback<Rec>> ctrl(model, cost, s, FixedFeedback<Rec>{Rec{law, &log}});
    const X xn0(U01(rng) - 0.5, U01(rng) - 0.5, U01(rng) - 0.5);
    X e0 = trial % 2 == 0 ? X(metric.W(xn0) * cost.a) : X(G(rng), G(rng), G(rng));  // along W grad q (tight) or random
    if (!(e0.norm() > 1e-9)) e0 = X(1, 0, 0);
    e0 *= (0.3 + 0.4 * U01(rng)) / e0.norm();
    const X x0 = xn0 + e0;
    ctrl.set_nominal_state(xn0);
    const auto rep = ctrl.step(x0);
    const int N = s.samples, T = s.horizon;
    REQUIRE(log.size() == static_cast<std::size_t>(N * T));
    const double d0 = geodesic_distance_upper(metric, law.solver(), xn0, x0);
    // (a) contraction inside the rollouts, and the box the rollouts visit.
    X lo = x0.cwiseMin(xn0), hi = x0.cwiseMax(xn0);
    for (int n = 0; n < N; ++n)
      for (int t = 0; t < T; ++t) {
        const auto& [x, xn] = log[static_cast<std::size_t>(n * T + t)];
        lo = lo.cwiseMin(x.cwiseMin(xn));
        hi = hi.cwiseMax(x.cwiseMax(xn));
        if (t == 0) continue;
        const double ratio = geodesic_distance_upper(metric, law.solver(), xn, x) / (std::pow(gamma, t) * d0);
        worst_contraction = std::max(worst_contraction, ratio);
        if (t == T - 1) tightest_final = std::max(tightest_final, ratio);
      }
    // L^W over the visited box plus 10% of its size on each side (the last step is not in the log).
    const X pad = 0.1 * (hi - lo) + X::Constant(0.05);
    const X blo = (lo - pad).cwiseMax(metric.region_lower), bhi = (hi + pad).cwiseMin(metric.region_upper);
    const auto lw = sampled_metric_lipschitz([&](const X&) { return cost.a; }, metric, blo, bhi, cost.a.norm(), 4000,
                                             static_cast<std::uint64_t>(trial), 0.1);
    const double lw_used = mutation == "lw_quarter" ? lw.value / 4 : lw.value;
    const double growth = lemma3_growth_factor(lw_used, lw_used, gamma, T);
    // (b) per rollout, with the controller's own costs.
    const auto& aug = ctrl.last_augmented_costs();
    std::vector<double> open(static_cast<std::size_t>(N)), state_gap(open.size());
    for (int n = 0; n < N; ++n) {
      const auto& a = aug[static_cast<std::size_t>(n)];
      state_gap[static_cast<std::size_t>(n)] = a.real_state - a.nominal_state;
      open[static_cast<std::size_t>(n)] = a.nominal_open_loop;
      worst_gap = std::max(worst_gap, state_gap[static_cast<std::size_t>(n)] / (growth * d0));
    }
    // (c) the free energies the controller reports.
    const FreeEnergy<double> fn = free_energy(open.data(), N, s.lambda);
    double jensen = 0;
    for (int n = 0; n < N; ++n)
      jensen += unnormalised_weight(open[static_cast<std::size_t>(n)], fn.min_cost, s.lambda) / fn.normalizer *
                state_gap[static_cast<std::size_t>(n)];
    const double dF = rep.free_energy_real - rep.free_energy_nominal;
    INFO("trial " << trial << ": d_M(x0, x*0) " << d0 << ", L^W " << lw.value << " on [" << blo.transpose() << "] x [" << bhi.transpose()
                  << "], F(x) - F(x*) " << dF << ", Jensen state part " << jensen << ", G_LR " << rep.likelihood_ratio_gap);
    REQUIRE(dF <= jensen + rep.likelihood_ratio_gap + 1e-9 * (1 + std::abs(dF)));
    REQUIRE(dF <= growth * d0 + rep.likelihood_ratio_gap + 1e-9 * (1 + std::abs(dF)));
    lr_needed += dF > jensen + 1e-9 * (1 + std::abs(dF)) ? 1 : 0;
  }
  INFO("worst d_M(t) / (gamma^t d_M(0)) " << worst_contraction << ", largest at t = T - 1 " << tightest_final
                                          << ", worst state gap / bound " << worst_gap << ", trials needing G_LR " << lr_needed);
  CHECK(worst_contraction <= 1.02);  // (a) the certificate holds in the rollouts (2%: discrete time, docs/lemma3.md)
  CHECK(tightest_final >= 0.8);      // (a) ... and is tight: gamma = 1 would leave at most gamma^(T-1) = 0.48 of it
  CHECK(worst_gap <= 1.0);           // (b)
  CHECK(worst_gap > 0.3);            // (b) tight enough that L^W / 4 fails
  CHECK(lr_needed > 0);              // (c) the likelihood-ratio gap is a real term
}

TEST_CASE("E_M^V: the 99% bootstrap error covers at its stated level where the sample sees the weights",
          "[rmppi][lemma3][free_energy]") {
  // Three cost distributions over N = 256 rollouts: 0.02 x (noncentral chi-square, 30 degrees of
  // freedom) (even weights, ESS > 100); Gaussian costs of standard deviation 2.5 lambda (log-normal
  // weights, ESS about 12); 1.5 x the chi-square (one or two rollouts carry the weight, ESS about
  // 1.5). Over R = 300 independent seeds: coverage = fraction of seeds with |F_MC - mean F_MC| <=
  // E_M^V, E_M^V = free_energy_bootstrap_error at level 0.99, 3 delta-method standard errors, and the
  // larger of the two (the programs' estimate).
  // At a large ESS the stated level is checked statistically: a coverage of 99% gives 3 misses in
  // expectation and P(misses >= 10) = 0.001, while the old estimate's 86% would give 42. At a small
  // ESS no estimate from the sample alone reaches its level (the sample does not see the tail):
  // the measured coverages are the ones docs/lemma3.md states, and the test holds them to their
  // binomial 99% ranges.
  const int N = 256, R = 300;
  const double lambda = 1.0;
  for (int kind = 0; kind < 3; ++kind) {
    std::mt19937_64 rng(static_cast<std::uint64_t>(21 + kind));
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> F(R), e_boot(R), e_delta(R), ess(R);
    std::vector<double> costs(N);
    for (int r = 0; r < R; ++r) {
      for (auto& c : costs) {
        if (kind == 1) {
          c = 2.5 * g(rng);
          continue;
        }
        double v = 0;
        for (int i = 0; i < 30; ++i) {
          const double z = g(rng) + 1;
          v += z * z;
        }
        c = (kind == 0 ? 0.02 : 1.5) * v;
      }
      const auto f = free_energy(costs.data(), N, lambda);
      F[r] = f.value;
      ess[r] = f.effective_samples;
      e_delta[r] = 3 * f.std_error;
      e_boot[r] = free_energy_bootstrap_error(costs.data(), N, lambda, 0.99, 500, static_cast<std::uint64_t>(r));
    }
    double mean = 0, mean_ess = 0;
    for (int r = 0; r < R; ++r) {
      mean += F[r] / R;
      mean_ess += ess[r] / R;
    }
    const auto misses = [&](const std::vector<double>& E) {
      int out = 0;
      for (int r = 0; r < R; ++r) out += std::abs(F[r] - mean) <= E[r] ? 0 : 1;
      return out;
    };
    std::vector<double> e_used(R);  // the programs' E_M^V: the larger of the two
    for (int r = 0; r < R; ++r) e_used[r] = std::max(e_boot[r], e_delta[r]);
    INFO("kind " << kind << " mean ESS " << mean_ess << "; misses of " << R << ": bootstrap 99% " << misses(e_boot)
                 << ", delta 3 sigma " << misses(e_delta) << ", the larger " << misses(e_used));
    CHECK(misses(e_used) <= std::min(misses(e_boot), misses(e_delta)));
    if (kind == 0) {
      REQUIRE(mean_ess > 100);
      CHECK(misses(e_boot) <= 9);  // consistent with 99%, not with 95% (15 expected) or 86%
    } else if (kind == 1) {
      REQUIRE(mean_ess > 5);
      REQUIRE(mean_ess < 30);
      CHECK(misses(e_boot) >= 12);  // measured 91% coverage (27 misses): stated as such, not as 99%
      CHECK(misses(e_boot) <= 50);
      CHECK(misses(e_used) >= 6);   // the larger of the two: measured 94% (docs/lemma3.md)
      CHECK(misses(e_used) <= 35);
    } else {
      REQUIRE(mean_ess < 3);
      CHECK(misses(e_boot) >= 20);  // measured 87% coverage (40 misses)
      CHECK(misses(e_boot) <= 62);
      CHECK(misses(e_delta) > misses(e_boot) + 60);  // the delta method (at most 3 lambda) covers far less
    }
  }
  const double two[2] = {1.0, 2.0};
  CHECK_THROWS_WITH(free_energy_bootstrap_error(two, 1, 1.0, 0.99), Catch::Matchers::Contains("n = 1"));
  CHECK_THROWS_WITH(free_energy_bootstrap_error(two, 2, 1.0, 1.5), Catch::Matchers::Contains("level = 1.5"));
  CHECK_THROWS_WITH(free_energy_jackknife_std_error(two, 1, 1.0), Catch::Matchers::Contains("n = 1"));
  CHECK_THROWS_WITH(free_energy_bootstrap_std_error(two, 2, 1.0, 1), Catch::Matchers::Contains("resamples = 1"));
  // Deterministic for a seed.
  CHECK(free_energy_bootstrap_error(two, 2, 1.0, 0.9, 50, 3) == free_energy_bootstrap_error(two, 2, 1.0, 0.9, 50, 3));
}

TEST_CASE("Lemma 3 helpers: singular value, sampled rate, analytic L^W, lemma3_bound = lemma3_terms", "[rmppi][lemma3]") {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> G(0.0, 1.0);
  for (int k = 0; k < 50; ++k) {
    Mat<double, 4, 4> A;
    for (int i = 0; i < 16; ++i) A(i) = G(rng);
    const Eigen::JacobiSVD<Mat<double, 4, 4>> svd(A);
    REQUIRE(largest_singular_value<double, 4>(A) == Approx(svd.singularValues()(0)).epsilon(1e-10));
  }
  // Linear model x+ = x + dt u with the gain K = -k I: the rate is |1 - dt k| at every state.
  const LinearTestModel lin;
  const std::vector<Vec<double, 2>> xs(4, Vec<double, 2>::Zero()), us(3, Vec<double, 2>::Zero());
  for (double k : {2.0, 25.0}) {
    const std::vector<Mat<double, 2, 2>> K(3, -k * Mat<double, 2, 2>::Identity());
    CHECK(closed_loop_sampled_rate(lin, xs, us, K, Vec<double, 2>(0.1, 0), 0.1, 3, 1) == Approx(std::abs(1 - 0.1 * k)));
  }
  CHECK_THROWS_WITH(closed_loop_sampled_rate(lin, xs, std::vector<Vec<double, 2>>{}, std::vector<Mat<double, 2, 2>>{},
                                                Vec<double, 2>::Zero(), 0.0, 1, 1),
                    Catch::Matchers::Contains("expected T + 1"));
  // Quadratic cost with constant W: the vertex maximum is the supremum (dense sampling never exceeds it).
  const auto metric = ccm::published_double_integrator_metric(0.8);
  const Mat<double, 4, 4> W = metric.W(State4(State4::Zero()));
  const Mat<double, 4, 4> Q = Vec<double, 4>(1, 2, 0.5, 3).asDiagonal();
  const State4 r(0.5, -0.25, 0, 1), lo(-1, -2, -1, -1), hi(2, 1, 1, 3);
  const double lw = quadratic_cost_metric_lipschitz<double, 4>(Q, r, W, lo, hi);
  std::uniform_real_distribution<double> U01(0.0, 1.0);
  double sampled = 0;
  for (int k = 0; k < 20000; ++k) {
    State4 x;
    for (int i = 0; i < 4; ++i) x(i) = lo(i) + (hi(i) - lo(i)) * U01(rng);
    const State4 gq = Q * (x - r);
    sampled = std::max(sampled, std::sqrt(gq.dot(W * gq)));
  }
  CHECK(sampled <= lw * (1 + 1e-12));
  CHECK(sampled > 0.9 * lw);
  // Block bound >= sqrt(g^T W g) for gradients within the block bounds.
  const double Gp = 3, Gv = 0.5;
  const double lb = metric_lipschitz_from_blocks<double, 4>(W, {{0, 2, Gp}, {2, 2, Gv}});
  for (int k = 0; k < 2000; ++k) {
    State4 gq(G(rng), G(rng), G(rng), G(rng));
    gq.head<2>() *= Gp * U01(rng) / gq.head<2>().norm();
    gq.tail<2>() *= Gv * U01(rng) / gq.tail<2>().norm();
    REQUIRE(std::sqrt(gq.dot(W * gq)) <= lb * (1 + 1e-12));
  }
  CHECK_THROWS_WITH((metric_lipschitz_from_blocks<double, 4>(W, {{0, 3, 1.0}, {2, 2, 1.0}})), Catch::Matchers::Contains("two blocks"));
  // lemma3_bound in the Euclidean form equals the controllers' lemma3_terms.
  Settings<double, 2> s = circle_settings();
  s.lemma3.gamma = 0.93;
  s.lemma3.tracking_constant = 2.5;
  const DIModel model = di_model(0.02);
  const State4 x(2, 0.1, 0.3, 1.9), xn(2.05, 0, 0, 2);
  const Control2 u(0.5, -0.25);
  StepReport<double, 4, 2> rep;  // the measured inputs a controller would report
  rep.u_applied = u;
  rep.x_nominal = xn;
  rep.alpha = s.alpha;
  rep.horizon = s.horizon;
  rep.free_energy_bound = 12.0;
  rep.free_energy_real = 15.0;
  rep.step_distance = (model.step(x, u) - x).norm();
  rep.tracking_distance = (xn - x).norm();
  s.lemma3.mc_error_bound = 0.75;
  const auto t = Lemma3Diagnostics<double>(s.lemma3).evaluate(rep);
  const double growth = lemma3_growth_factor(s.lemma3.lipschitz_terminal, s.lemma3.lipschitz_running, s.lemma3.gamma,
                                             s.horizon, s.lemma3.tracking_constant);
  const auto b = lemma3_bound(s.alpha, 12.0, 15.0, 0.75, growth, (model.step(x, u) - x).norm(), (xn - x).norm());
  CHECK(b.growth_factor == Approx(t.growth_factor).epsilon(1e-14));
  CHECK(b.rhs == Approx(t.rhs).epsilon(1e-14));
  CHECK(b.rhs_proof == Approx(t.rhs_proof).epsilon(1e-14));
  CHECK_THROWS_WITH(lemma3_bound(1.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0), Catch::Matchers::Contains("mc_error"));
  // The two-report form: E_M^V and G_LR of the next report (the step that estimates F_MC(x_1)).
  StepReport<double, 4, 2> next = rep;
  next.likelihood_ratio_gap = 2.5;
  next.std_error_real = 0.4;
  next.std_error_nominal = 0.1;
  Lemma3Settings<double> l = s.lemma3;
  l.mc_error_bound = -1;  // from the reports' standard errors
  const auto t2 = lemma3_terms(l, rep, next);
  const auto b2 = lemma3_bound(s.alpha, 12.0, 15.0, l.mc_error_sigmas * 0.4, growth, (model.step(x, u) - x).norm(),
                               (xn - x).norm(), 0.0, 2.5);
  CHECK(t2.likelihood_ratio_gap == 2.5);
  CHECK(t2.rhs == Approx(b2.rhs).epsilon(1e-14));
  CHECK(t2.rhs_proof == Approx(b2.rhs_proof).epsilon(1e-14));
  next.likelihood_ratio_gap = std::nan("");
  CHECK_THROWS_WITH(lemma3_terms(l, rep, next), Catch::Matchers::Contains("likelihood_ratio_gap"));
  // The growth factor's sum runs over t = 1..T (costs after each step): closed form at gamma = 0.5, T = 3.
  CHECK(lemma3_growth_factor(2.0, 1.0, 0.5, 3) == Approx(2.0 * 0.125 + (0.5 + 0.25 + 0.125)).epsilon(1e-15));
  CHECK(lemma3_growth_factor(2.0, 1.0, 1.0, 3) == Approx(2.0 + 3.0).epsilon(1e-15));
  CHECK(lemma3_growth_factor(0.0, 1.0, 2.0, 3) == Approx(2.0 + 4.0 + 8.0).epsilon(1e-15));
}
