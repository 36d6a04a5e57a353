// Lemma 3 in the contraction metric (docs/lemma3.md) and the pieces of every form of the bound:
//  - the metric-form inequality F(x_0) <= F(x*_0) + (L_phi^W gamma^T + L_q^W sum gamma^t) d_M(x_0, x*_0)
//    per rollout and for the free energies, under the CCM law (double integrator with the certified
//    constant metric; Manchester-3 with the committed metric), over random seeds, costs and states,
//    and its mutations (the square root of L^W dropped, M in
//    place of W) violate it on some case, so the property is not vacuous;
//  - E_M^V: the resampling estimates cover the seed-to-seed spread of F_MC at a small effective
//    sample size where the delta-method estimate understates it;
//  - the helpers (largest singular value, worst-case rate, analytic L^W, geodesic distance,
//    lemma3_bound equal to lemma3_terms).
#include <catch2/catch.hpp>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <random>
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
// (nominal) and compares per rollout S(V, x_0) - S(V, x*_0) (state costs, the likelihood term is
// shared) with the metric-form delta_1 for L^W = lw and its mutations.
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
  std::vector<double> real(static_cast<std::size_t>(s.samples)), nominal(real.size());
  for (int n = 0; n < s.samples; ++n) {
    const auto r = augmented_rollout(model, cost, fb, c, x0, xn0, U.data(), s.horizon, n, nullptr);
    const double gap = r.real_state - r.nominal_state;
    o.worst_ratio = std::max(o.worst_ratio, gap / (growth * d_metric));
    o.worst_ratio_no_sqrt = std::max(o.worst_ratio_no_sqrt, gap / (growth_no_sqrt * d_metric));
    o.worst_ratio_swapped = std::max(o.worst_ratio_swapped, gap / (growth_swapped * d_metric));
    const double shared = r.nominal_open_loop - r.nominal_state;
    real[static_cast<std::size_t>(n)] = r.real_state + shared;
    nominal[static_cast<std::size_t>(n)] = r.nominal_state + shared;
  }
  const double F_real = free_energy(real.data(), s.samples, s.lambda).value;
  const double F_nom = free_energy(nominal.data(), s.samples, s.lambda).value;
  o.free_energy_holds = F_real <= F_nom + growth * d_metric + 1e-9;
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

TEST_CASE("E_M^V: resampling errors cover the seed-to-seed spread of F_MC where the delta method understates it",
          "[rmppi][lemma3][free_energy]") {
  // Three cost distributions over N = 256 rollouts: S / lambda = 1.5 x (noncentral chi-square, 30
  // degrees of freedom), where one or two rollouts carry the weight (ESS about 1.5); Gaussian costs
  // of standard deviation 2.5 lambda (log-normal weights, ESS about 12); 0.02 x the chi-square (even
  // weights, ESS > 100). Over R independent seeds: the spread sd(F_MC), and the coverage = fraction
  // of seeds with |F_MC - mean F_MC| <= E_M^V, E_M^V = 3 standard errors of each estimator.
  const int N = 256, R = 200;
  const double lambda = 1.0;
  for (int kind = 0; kind < 3; ++kind) {
    std::mt19937_64 rng(static_cast<std::uint64_t>(11 + kind));
    std::normal_distribution<double> g(0.0, 1.0);
    std::vector<double> F(R), e_delta(R), e_res(R), ess(R);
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
        c = (kind == 0 ? 1.5 : 0.02) * v;
      }
      const auto f = free_energy(costs.data(), N, lambda);
      F[r] = f.value;
      ess[r] = f.effective_samples;
      e_delta[r] = 3 * f.std_error;
      // The programs' estimate (free_energy_bound): the larger of jackknife and bootstrap.
      e_res[r] = 3 * std::max(free_energy_jackknife_std_error(costs.data(), N, lambda),
                              free_energy_bootstrap_std_error(costs.data(), N, lambda, 200, static_cast<std::uint64_t>(r)));
    }
    double mean = 0, mean_ess = 0;
    for (int r = 0; r < R; ++r) {
      mean += F[r] / R;
      mean_ess += ess[r] / R;
    }
    double var = 0;
    for (double v : F) var += (v - mean) * (v - mean) / (R - 1);
    const double spread = std::sqrt(var);
    const auto coverage = [&](const std::vector<double>& E) {
      int in = 0;
      for (int r = 0; r < R; ++r) in += std::abs(F[r] - mean) <= E[r] ? 1 : 0;
      return double(in) / R;
    };
    const auto median = [](std::vector<double> v) {
      std::sort(v.begin(), v.end());
      return v[v.size() / 2];
    };
    INFO("kind " << kind << " mean ESS " << mean_ess << " sd(F_MC) over seeds " << spread << "; median E_M^V: delta "
                 << median(e_delta) << ", resampling " << median(e_res) << "; coverage: delta " << coverage(e_delta)
                 << ", resampling " << coverage(e_res));
    if (kind == 0) {  // few effective samples: the delta method's 3 lambda sqrt(1/ESS - 1/N) < 3 lambda
      REQUIRE(mean_ess < 3);
      CHECK(median(e_delta) < spread);           // the old estimate is below even one spread ...
      CHECK(median(e_res) > 1.5 * spread);       // ... the new one well above it
      CHECK(coverage(e_delta) < 0.6);
      CHECK(coverage(e_res) > coverage(e_delta) + 0.3);
      CHECK(coverage(e_res) >= 0.8);             // measured 0.875: still short of 3-sigma coverage
    } else if (kind == 1) {
      REQUIRE(mean_ess > 5);
      REQUIRE(mean_ess < 30);
      // Heavy-tailed weights: the sample misses the tail, and every estimate from it understates a
      // little (measured: sd 0.53, median E_M^V / 3 delta 0.32, resampling 0.36; coverage 0.92 and
      // 0.93). The resampling estimate is the larger and covers at least as often.
      CHECK(median(e_res) > median(e_delta));
      CHECK(coverage(e_res) >= 0.9);
      CHECK(coverage(e_res) >= coverage(e_delta));
    } else {
      REQUIRE(mean_ess > 100);
      CHECK(coverage(e_delta) >= 0.95);  // at a large ESS both cover ...
      CHECK(coverage(e_res) >= 0.95);
      CHECK(median(e_res) < 1.3 * median(e_delta));  // ... and the resampling error is not much larger
    }
  }
  const double two[2] = {1.0, 2.0};
  CHECK_THROWS_WITH(free_energy_jackknife_std_error(two, 1, 1.0), Catch::Matchers::Contains("n = 1"));
  CHECK_THROWS_WITH(free_energy_bootstrap_std_error(two, 2, 1.0, 1), Catch::Matchers::Contains("resamples = 1"));
  // Deterministic for a seed.
  CHECK(free_energy_bootstrap_std_error(two, 2, 1.0, 50, 3) == free_energy_bootstrap_std_error(two, 2, 1.0, 50, 3));
}

TEST_CASE("Lemma 3 helpers: singular value, worst-case rate, analytic L^W, lemma3_bound = lemma3_terms", "[rmppi][lemma3]") {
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
    CHECK(closed_loop_worst_case_rate(lin, xs, us, K, Vec<double, 2>(0.1, 0), 0.1, 3, 1) == Approx(std::abs(1 - 0.1 * k)));
  }
  CHECK_THROWS_WITH(closed_loop_worst_case_rate(lin, xs, std::vector<Vec<double, 2>>{}, std::vector<Mat<double, 2, 2>>{},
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
}
