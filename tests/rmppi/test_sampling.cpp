// Philox known answers, noise statistics, Lemma 1 (property test), Lemma 2 (importance weight =
// density ratio), Lemma 3 (its first inequality as a property under exact contraction; Lipschitz
// estimates), the rollout cost conventions (summed, not averaged), settings validation.
#include <type_traits>

#include <catch2/catch.hpp>

#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "ccmkit/systems/flexible_link.hpp"
#include "ccmkit/systems/kinematic_car.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "ccmkit/systems/pvtol.hpp"
#include "ccmkit/systems/scalar_cast.hpp"
#include "rmppi_test_helpers.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

TEST_CASE("Philox4x32-10 reproduces the Random123 known-answer vectors", "[rmppi][philox]") {
  struct Kat {
    Philox4x32 ctr;
    std::uint32_t k0, k1;
    Philox4x32 expect;
  };
  const Kat kats[] = {
      {{{0u, 0u, 0u, 0u}}, 0u, 0u, {{0x6627e8d5u, 0xe169c58du, 0xbc57ac4cu, 0x9b00dbd8u}}},
      {{{0xffffffffu, 0xffffffffu, 0xffffffffu, 0xffffffffu}}, 0xffffffffu, 0xffffffffu,
       {{0x408f276du, 0x41c83b0eu, 0xa20bc7c6u, 0x6d5451fdu}}},
      {{{0x243f6a88u, 0x85a308d3u, 0x13198a2eu, 0x03707344u}}, 0xa4093822u, 0x299f31d0u,
       {{0xd16cfe09u, 0x94fdccebu, 0x5001e420u, 0x24126ea1u}}},
  };
  for (const auto& k : kats) {
    const Philox4x32 r = philox4x32_10(k.ctr, k.k0, k.k1);
    for (int i = 0; i < 4; ++i) CHECK(r.v[i] == k.expect.v[i]);
  }
}

TEST_CASE("Sampled noise has covariance Sigma and is keyed on (seed, iteration, sample, t)", "[rmppi][noise]") {
  Settings<double, 2> s;
  s.sigma << 0.5, 0.2, 0.2, 0.3;
  const auto c = detail::make_constants(di_model(), s);
  const int n = 200000;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int i = 0; i < n; ++i) {
    const Control2 e = sample_noise(c, i % 1000, i / 1000);
    mean += e;
    cov += e * e.transpose();
  }
  mean /= n;
  cov /= n;
  CHECK(mean.norm() < 5 * std::sqrt(0.5 / n));
  CHECK((cov - s.sigma).cwiseAbs().maxCoeff() < 0.01);
  // Keying: changing any of seed, iteration, stream, sample or t changes the draw; same key repeats.
  auto c2 = c;
  const Control2 base = sample_noise(c, 3, 7);
  CHECK((sample_noise(c2, 3, 7) - base).norm() == 0.0);
  c2.key.seed = 1;
  CHECK((sample_noise(c2, 3, 7) - base).norm() > 0.0);
  c2 = c;
  c2.key.iteration = 1;
  CHECK((sample_noise(c2, 3, 7) - base).norm() > 0.0);
  c2 = c;
  c2.key.stream = 1;
  CHECK((sample_noise(c2, 3, 7) - base).norm() > 0.0);
  CHECK((sample_noise(c, 4, 7) - base).norm() > 0.0);
  CHECK((sample_noise(c, 3, 8) - base).norm() > 0.0);
  // More than four channels use further Philox blocks, still standard normal.
  NoiseKey key;
  double m2 = 0;
  for (int i = 0; i < 20000; ++i) m2 += standard_normal<Vec<double, 6>>(key, i, 0)(5) * standard_normal<Vec<double, 6>>(key, i, 0)(5);
  CHECK(std::abs(m2 / 20000 - 1.0) < 0.05);
}

TEST_CASE("Lemma 1: mixed cost <= alpha iff S <= alpha (random S, S_hat, alpha)", "[rmppi][lemma1]") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int branch_min_above = 0, branch_s_above = 0, below = 0, above = 0;
  for (int i = 0; i < 200000; ++i) {
    const double alpha = 0.01 + 100 * U(rng);
    const double S = 3 * alpha * U(rng);
    const double S_hat = 3 * alpha * U(rng);
    const double m = mixed_cost(S, S_hat, alpha);
    REQUIRE((m <= alpha) == (S <= alpha));
    REQUIRE(m >= S);
    // closed form of the max/min, checked independently
    const double expect = 0.5 * S + 0.5 * std::max(std::min(S_hat, alpha), S);
    REQUIRE(m == Approx(expect).epsilon(1e-14));
    (std::min(S_hat, alpha) > S ? branch_min_above : branch_s_above)++;
    (S <= alpha ? below : above)++;
  }
  CHECK(branch_min_above > 1000);
  CHECK(branch_s_above > 1000);
  CHECK(below > 1000);
  CHECK(above > 1000);
  // Boundary: S == alpha gives mixed == alpha.
  CHECK(mixed_cost(5.0, 100.0, 5.0) == 5.0);
}

namespace {
// log N(v; mean, Sigma), computed directly with Eigen's LLT (independent of the library code).
double log_gauss(const Eigen::Vector2d& v, const Eigen::Vector2d& mean, const Eigen::Matrix2d& Sigma) {
  const Eigen::LLT<Eigen::Matrix2d> llt(Sigma);
  const Eigen::Vector2d d = v - mean;
  const double quad = d.dot(llt.solve(d));
  const double logdet = 2 * std::log(llt.matrixL()(0, 0) * llt.matrixL()(1, 1));
  return -0.5 * quad - 0.5 * logdet - std::log(2 * M_PI);
}
}  // namespace

TEST_CASE("Lemma 2: the importance weight equals dP/dQ_A computed from the densities", "[rmppi][lemma2]") {
  const DIModel model = di_model(0.05);
  QuadraticTrackingCost<double, 4> cost;
  cost.Q = Vec<double, 4>(3, 2, 0.5, 0.1).asDiagonal();
  cost.Qf = 2 * cost.Q;
  Settings<double, 2> s;
  s.sigma << 0.8, 0.3, 0.3, 0.5;
  s.lambda = 0.7;
  s.beta = 0.0;
  auto c = detail::make_constants(model, s);
  const ConstantGains gains(3.0, 2.5, 12);
  const GainView fb = gains.feedback();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(0, 1);
  const int T = 12;
  for (int trial = 0; trial < 50; ++trial) {
    c.key.iteration = static_cast<std::uint32_t>(trial);
    std::vector<Control2> U(T), eps(T);
    for (auto& u : U) u = Control2(g(rng), g(rng));
    const State4 x0(g(rng), g(rng), g(rng), g(rng));
    const State4 xn0 = x0 + 0.5 * State4(g(rng), g(rng), g(rng), g(rng));
    const auto r = augmented_rollout(model, cost, fb, c, x0, xn0, U.data(), T, trial, eps.data());
    // Re-simulate the real system to get the feedback k_t and the applied v_t = u_t + k_t + eps_t.
    double log_p = 0, log_qa = 0, log_q_open = 0, log_p_open = 0;
    State4 x = x0, xn = xn0;
    for (int t = 0; t < T; ++t) {
      const Control2 k = fb(t, x, xn, U[t]);
      const Control2 v = U[t] + k + eps[t];
      log_p += log_gauss(v, Eigen::Vector2d::Zero(), s.sigma);
      log_qa += log_gauss(v, U[t] + k, s.sigma);
      const Control2 vn = U[t] + eps[t];
      log_p_open += log_gauss(vn, Eigen::Vector2d::Zero(), s.sigma);
      log_q_open += log_gauss(vn, U[t], s.sigma);
      x = model.step(x, v);
      xn = model.step(xn, vn);
    }
    // exp(-(S_real - S_state)/lambda) = dP/dQ_A (beta = 0).
    REQUIRE(-(r.real - r.real_state) / s.lambda == Approx(log_p - log_qa).margin(1e-10));
    // Nominal (open-loop) term with weight lambda: exp(-(S_nom - mixed)/lambda) = dP/dQ.
    const double mixed = mixed_cost(r.nominal_state, r.hat, s.alpha);
    REQUIRE(-(r.nominal - mixed) / s.lambda == Approx(log_p_open - log_q_open).margin(1e-10));
    REQUIRE(-(r.nominal_open_loop - r.nominal_state) / s.lambda == Approx(log_p_open - log_q_open).margin(1e-10));
    // The open-loop rollout (MPPI) has the same term.
    const auto o = open_loop_rollout(model, cost, c, xn0, U.data(), T, trial, nullptr);
    REQUIRE(o.state == Approx(r.nominal_state).epsilon(1e-13));
    REQUIRE(-(o.total - o.state) / s.lambda == Approx(log_p_open - log_q_open).margin(1e-10));
  }
}

TEST_CASE("Costs are summed over the horizon (q after every step, phi at the end), not averaged", "[rmppi][cost]") {
  struct UnitCost {
    double running(const State4&, int) const { return 1.0; }
    double terminal(const State4&) const { return 10.0; }
  };
  const DIModel model = di_model();
  Settings<double, 2> s;
  s.sigma = 1e-3 * Mat<double, 2, 2>::Identity();
  const auto c = detail::make_constants(model, s);
  std::vector<Control2> U(37, Control2::Zero());
  const auto o = open_loop_rollout(model, UnitCost{}, c, State4::Zero(), U.data(), 37, 0, nullptr);
  CHECK(o.state == 47.0);
  CHECK(o.total == 47.0);  // U = 0: no likelihood-ratio term
}

TEST_CASE("Bad settings throw std::invalid_argument naming the setting", "[rmppi][settings]") {
  using Catch::Matchers::Contains;
  const DIModel model = di_model();
  const QuadraticTrackingCost<double, 4> cost;
  auto make = [&](auto mutate) {
    Settings<double, 2> s;
    s.samples = 8;
    s.horizon = 5;
    mutate(s);
    return Rmppi<DIModel, QuadraticTrackingCost<double, 4>, FixedFeedback<NoFeedback<DIModel>>>(model, cost, s);
  };
  using SS = Settings<double, 2>;
  REQUIRE_NOTHROW(make([](SS&) {}));
  REQUIRE_THROWS_AS(make([](SS& s) { s.alpha = 0; }), std::invalid_argument);
  REQUIRE_THROWS_WITH(make([](SS& s) { s.alpha = 0; }), Contains("alpha"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.alpha = -3; }), Contains("alpha"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.lambda = 0; }), Contains("lambda"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.lambda = -1; }), Contains("lambda"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.sigma(1, 1) = -1; }), Contains("sigma"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.sigma << 1, 2, 2, 1; }), Contains("positive definite"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.sigma(0, 1) = 0.5; }), Contains("symmetric"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.samples = 0; }), Contains("samples"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.candidates = 8; }), Contains("candidates"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.candidates = 1; }), Contains("candidates"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.candidate_samples = 0; }), Contains("candidate_samples"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.horizon = 1; }), Contains("horizon"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.beta = 1; }), Contains("beta"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.threads = 0; }), Contains("threads"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.control_lower(0) = 2; s.control_upper(0) = 1; }), Contains("control_lower"));
  REQUIRE_THROWS_WITH(make([](SS& s) { s.control_lower(0) = 30; s.control_upper(0) = 40; }), Contains("control box"));
  // Each algorithm validates its own fields: MPPI has no threshold and no candidates.
  SS s_mppi;
  s_mppi.samples = 8;
  s_mppi.horizon = 5;
  s_mppi.alpha = -1;
  s_mppi.candidates = 4;
  REQUIRE_NOTHROW(Mppi<DIModel, QuadraticTrackingCost<double, 4>>(model, cost, s_mppi));
  REQUIRE_THROWS_WITH((TubeMppi<DIModel, QuadraticTrackingCost<double, 4>, FixedFeedback<NoFeedback<DIModel>>>(model, cost, s_mppi)),
                      Contains("alpha"));
  s_mppi.alpha = 1;
  REQUIRE_NOTHROW(TubeMppi<DIModel, QuadraticTrackingCost<double, 4>, FixedFeedback<NoFeedback<DIModel>>>(model, cost, s_mppi));
  REQUIRE_THROWS_WITH(validate(s_mppi), Contains("candidates"));  // the bundle checks every algorithm's fields
  // The Lemma 3 inputs belong to the diagnostics, which validate them.
  Lemma3Settings<double> l3;
  l3.tracking_constant = 0.5;
  REQUIRE_THROWS_WITH(Lemma3Diagnostics<double>(l3), Contains("tracking_constant"));
  Lemma3Diagnostics<double> diagnostics;
  l3.tracking_constant = 1;
  l3.mc_error_sigmas = 0;
  REQUIRE_THROWS_WITH(diagnostics.set_settings(l3), Contains("mc_error_sigmas"));
  CHECK(diagnostics.settings().mc_error_sigmas == 3);  // unchanged
  StepReport<double, 4, 2> mppi_report;  // MPPI reports no threshold: the diagnostics need one
  mppi_report.horizon = 5;
  REQUIRE_THROWS_WITH(diagnostics.evaluate(mppi_report), Contains("alpha"));
  l3.mc_error_sigmas = 3;
  l3.alpha = 10;
  diagnostics.set_settings(l3);
  CHECK(diagnostics.evaluate(mppi_report).alpha_minus_free_energy_nominal == 10);
}

TEST_CASE("Lipschitz estimates for Lemma 3: empirical <= analytic, close for simple costs", "[rmppi][lemma3]") {
  // Linear cost: exact constant ||c||.
  const Vec<double, 4> lo = Vec<double, 4>(-3, -3, -4, -4), hi = -lo;
  const Vec<double, 4> cvec(1.0, -2.0, 0.5, 3.0);
  const double L_lin = estimate_lipschitz<double, 4>([&](const State4& x) { return cvec.dot(x); }, lo, hi, 20000, 1);
  CHECK(L_lin <= cvec.norm() * (1 + 1e-12));
  CHECK(L_lin > 0.95 * cvec.norm());
  // Robust circle cost on {r >= 1, |v| <= 4}: the estimate stays below the analytic bound and
  // sees the steep wall (slope crash_weight / (0.3 half_width)).
  CircleCost<double> cost;
  cost.robust = true;
  const double bound = cost.robust_lipschitz_bound(4.0 * std::sqrt(2.0), 1.0);
  auto q = [&](const State4& x) {
    State4 y = x;
    const double r = std::hypot(y(0), y(1));
    if (r < 1.0) y.head<2>() *= 1.0 / std::max(r, 1e-9);  // keep r >= 1
    return cost.state_cost(y);
  };
  const Vec<double, 4> lo2(1.0, 1.0, -4, -4), hi2(3.0, 3.0, 4, 4);
  const double L_est = estimate_lipschitz<double, 4>(q, lo2, hi2, 40000, 2);
  INFO("estimate " << L_est << " analytic " << bound);
  CHECK(L_est <= bound);
  CHECK(L_est > 0.5 * cost.crash_weight / (0.3 * cost.half_width));
  REQUIRE_THROWS_WITH((estimate_lipschitz<double, 4>(q, hi2, lo2)), Catch::Matchers::Contains("box is empty"));
}

TEST_CASE("Free energy ignores diverged rollouts and equals the closed form on finite ones", "[rmppi][free_energy]") {
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  const double costs[5] = {1.0, nan, 2.0, inf, 1.5};
  const auto f = free_energy(costs, 5, 0.5);
  const double expect = -0.5 * std::log((std::exp(-2.0) + std::exp(-4.0) + std::exp(-3.0)) / 5.0);
  CHECK(f.value == Approx(expect).epsilon(1e-12));
  CHECK(std::isfinite(f.std_error));
  const double all_bad[2] = {nan, inf};
  CHECK(std::isfinite(free_energy(all_bad, 2, 1.0).effective_samples));
}

TEST_CASE("scalar_cast copies every field of the settings into another scalar", "[rmppi][settings]") {
  Settings<double, 2> d;
  d.samples = 77;
  d.horizon = 13;
  d.lambda = 2.5;
  d.sigma << 0.5, 0.125, 0.125, 0.25;
  d.beta = 0.125;
  d.alpha = 42;
  d.candidates = 7;
  d.candidate_samples = 11;
  d.control_lower << -1.5, -2;
  d.control_upper << 1.5, 2;
  d.shift_fill << 0.25, -0.25;
  d.seed = 123456789012ull;
  d.threads = 3;
  d.lemma3.lipschitz_running = 1.5;
  d.lemma3.lipschitz_terminal = 2.5;
  d.lemma3.gamma = 0.875;
  d.lemma3.tracking_constant = 3.5;
  d.lemma3.mc_error_bound = 0.75;
  d.lemma3.mc_error_sigmas = 2;
  d.lemma3.disturbance_bound = 0.0625;
  d.lemma3.alpha = 17;
  const Settings<float, 2> f = scalar_cast<float>(d);
  const Settings<double, 2> b = scalar_cast<double>(f);  // every value above is exact in float
  CHECK(b.samples == d.samples);
  CHECK(b.horizon == d.horizon);
  CHECK(b.lambda == d.lambda);
  CHECK(b.sigma == d.sigma);
  CHECK(b.beta == d.beta);
  CHECK(b.alpha == d.alpha);
  CHECK(b.candidates == d.candidates);
  CHECK(b.candidate_samples == d.candidate_samples);
  CHECK(b.control_lower == d.control_lower);
  CHECK(b.control_upper == d.control_upper);
  CHECK(b.shift_fill == d.shift_fill);
  CHECK(b.seed == d.seed);
  CHECK(b.threads == d.threads);
  CHECK(b.lemma3.lipschitz_running == d.lemma3.lipschitz_running);
  CHECK(b.lemma3.lipschitz_terminal == d.lemma3.lipschitz_terminal);
  CHECK(b.lemma3.gamma == d.lemma3.gamma);
  CHECK(b.lemma3.tracking_constant == d.lemma3.tracking_constant);
  CHECK(b.lemma3.mc_error_bound == d.lemma3.mc_error_bound);
  CHECK(b.lemma3.mc_error_sigmas == d.lemma3.mc_error_sigmas);
  CHECK(b.lemma3.disturbance_bound == d.lemma3.disturbance_bound);
  CHECK(b.lemma3.alpha == d.lemma3.alpha);
  CHECK_NOTHROW(validate(f));
  // Each algorithm's settings: the bundle's conversion, then the cast, keep their fields.
  const RmppiSettings<float, 2> rf = scalar_cast<float>(d.rmppi());
  CHECK(rf.alpha == 42);
  CHECK(rf.candidates == 7);
  CHECK(rf.candidate_samples == 11);
  CHECK(rf.seed == d.seed);
  CHECK(rf.sigma == d.sigma.cast<float>());
  const TubeMppiSettings<double, 2> tb = scalar_cast<double>(scalar_cast<float>(d.tube_mppi()));
  CHECK(tb.alpha == 42);
  CHECK(tb.horizon == 13);
  CHECK(tb.shift_fill == d.shift_fill);
  const MppiSettings<double, 2> mb = scalar_cast<double>(scalar_cast<float>(d.mppi()));
  CHECK(mb.samples == 77);
  CHECK(mb.lambda == 2.5);
  CHECK(mb.control_upper == d.control_upper);
  CHECK(mb.threads == 3);
}

namespace {
// Records the nominal control the rollout passes to the law, and returns a fixed k.
struct NominalControlProbe {
  std::vector<Control2>* seen = nullptr;
  Control2 k = Control2(0.25, -0.5);
  Control2 operator()(int, const State4&, const State4&, const Control2& u_nom) const {
    seen->push_back(u_nom);
    return k;
  }
};
}  // namespace

TEST_CASE("Algorithm 2: the feedback gets the nominal system's applied control u* = clamp(U_t + eps_t)", "[rmppi][lemma3]") {
  // The CCM law's first variation uses u* at both ends of the geodesic: with U_t in its place the
  // energy-rate condition is evaluated for another nominal motion (docs/lemma3.md). The real system
  // applies clamp(u* + k).
  const DIModel model = di_model(0.05);
  QuadraticTrackingCost<double, 4> cost;
  Settings<double, 2> s;
  s.sigma = 2.0 * Mat<double, 2, 2>::Identity();
  s.control_lower = Vec<double, 2>::Constant(-1.0);
  s.control_upper = Vec<double, 2>::Constant(1.5);
  const auto c = detail::make_constants(model, s);
  std::vector<Control2> seen;
  const NominalControlProbe fb{&seen};
  std::mt19937_64 rng(9);
  std::normal_distribution<double> g(0, 1);
  const int T = 10;
  std::vector<Control2> U(T), eps(T);
  for (auto& u : U) u = Control2(g(rng), g(rng));
  const State4 x0(0.1, 0.2, 0.3, 0.4), xn0(0.0, 0.1, 0.0, 0.2);
  const auto r = augmented_rollout(model, cost, fb, c, x0, xn0, U.data(), T, 3, eps.data());
  REQUIRE(seen.size() == static_cast<std::size_t>(T));
  State4 x = x0, xn = xn0;
  int clamped = 0;
  for (int t = 0; t < T; ++t) {
    const Control2 v = U[t] + eps[t];
    const Control2 u_star = v.cwiseMax(s.control_lower).cwiseMin(s.control_upper);
    clamped += (u_star - v).norm() > 0 ? 1 : 0;
    CHECK((seen[static_cast<std::size_t>(t)] - u_star).norm() < 1e-15);
    x = model.step(x, Control2((u_star + fb.k).cwiseMax(s.control_lower).cwiseMin(s.control_upper)));
    xn = model.step(xn, u_star);
  }
  CHECK(clamped > 0);  // the box was reached, so u* differs from U_t + eps_t somewhere
  // The rollout's state costs are those of the real and nominal systems driven by these inputs.
  double real_state = 0, nominal_state = 0;
  {
    State4 a = x0, b = xn0;
    for (int t = 0; t < T; ++t) {
      const Control2 u_star = Control2(U[t] + eps[t]).cwiseMax(s.control_lower).cwiseMin(s.control_upper);
      a = model.step(a, Control2((u_star + fb.k).cwiseMax(s.control_lower).cwiseMin(s.control_upper)));
      b = model.step(b, u_star);
      real_state += cost.running(a, t + 1);
      nominal_state += cost.running(b, t + 1);
    }
    real_state += cost.terminal(a);
    nominal_state += cost.terminal(b);
  }
  CHECK(r.real_state == Approx(real_state).epsilon(1e-12));
  CHECK(r.nominal_state == Approx(nominal_state).epsilon(1e-12));
  CHECK((x - xn).norm() > 0);
}

namespace {
// x_{t+1} = x_t + dt u in the plane, unbounded controls: with k = -(1 - gamma)/dt (x - x*) the
// tracking error obeys e_{t+1} = gamma e_t exactly, the exponential-tracking assumption of Lemma 3
// with c = 1.
struct PlanarSingleIntegrator {
  using Scalar = double;
  static constexpr int kNX = 2, kNU = 2;
  using State = Vec<double, 2>;
  using Control = Vec<double, 2>;
  double dt = 0.1;
  State step(const State& x, const Control& u) const { return x + dt * u; }
  Control control_lower() const { return Control::Constant(-1e9); }
  Control control_upper() const { return Control::Constant(1e9); }
};
struct ContractingFeedback {
  double gain = 0;  // (1 - gamma) / dt
  Control2 operator()(int, const Vec<double, 2>& x, const Vec<double, 2>& xn, const Control2&) const {
    return -gain * (x - xn);
  }
};
// q(x) = w_q g(x), phi(x) = w_phi g(x) with g either ||x - centre|| or the linear a^T x (||a|| = 1):
// Lipschitz constants w_q and w_phi.
struct LipschitzCost {
  double w_q = 1, w_phi = 1;
  Vec<double, 2> centre = Vec<double, 2>::Zero(), a = Vec<double, 2>(1, 0);
  bool linear = false;
  double g(const Vec<double, 2>& x) const { return linear ? a.dot(x) : (x - centre).norm(); }
  double running(const Vec<double, 2>& x, int) const { return w_q * g(x); }
  double terminal(const Vec<double, 2>& x) const { return w_phi * g(x); }
};
}  // namespace

TEST_CASE("Lemma 3 core: F(x_0) <= F(x*_0) + (L_phi gamma^T + L_q sum gamma^t) ||x_0 - x*_0|| under exact contraction",
          "[rmppi][lemma3]") {
  // The proof's first step (eq. real_nominal_FE) as a property over random Lipschitz costs, states,
  // rates and horizons: per rollout S(V, x_0) <= S(V, x*_0) + delta_1, hence the same for the
  // Monte-Carlo free energies of the state costs; the controllers' estimates (whose likelihood-ratio
  // terms differ) need the measured gap G_LR on top. delta_1 uses lemma3_terms' growth factor, so a
  // wrong gamma power or geometric sum fails here. For a linear cost along e_0 the per-rollout gap
  // is exact: with q after every step (t = 1..T) it is (L_q sum_{t=1..T} gamma^t + L_phi gamma^T) ||e_0||,
  // which is the growth factor.
  const PlanarSingleIntegrator model;
  static_assert(RolloutModel<PlanarSingleIntegrator>);
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  std::normal_distribution<double> G(0.0, 1.0);
  int lr_term_needed = 0;
  for (int trial = 0; trial < 60; ++trial) {
    const bool linear = trial % 2 == 1;
    Settings<double, 2> s;
    s.samples = 64;
    s.horizon = 3 + static_cast<int>(40 * U(rng));
    s.lambda = 0.2 + 3 * U(rng);
    s.sigma = (0.1 + U(rng)) * Mat<double, 2, 2>::Identity();
    s.seed = static_cast<std::uint64_t>(trial);
    const double gamma = 0.5 + 0.49 * U(rng);
    LipschitzCost cost;
    cost.linear = linear;
    cost.w_q = 0.1 + 5 * U(rng);
    cost.w_phi = 0.1 + 5 * U(rng);
    cost.centre = Vec<double, 2>(G(rng), G(rng));
    const Vec<double, 2> x0(G(rng), G(rng)), xn0 = x0 + (0.05 + 2 * U(rng)) * Vec<double, 2>(G(rng), G(rng)).normalized();
    const double e0 = (x0 - xn0).norm();
    cost.a = (x0 - xn0) / e0;
    s.lemma3.lipschitz_running = cost.w_q;
    s.lemma3.lipschitz_terminal = cost.w_phi;
    const auto c = detail::make_constants(model, s);
    const ContractingFeedback fb{(1 - gamma) / model.dt};
    std::vector<Control2> Useq(static_cast<std::size_t>(s.horizon));
    for (auto& u : Useq) u = Control2(G(rng), G(rng));
    s.lemma3.gamma = gamma;
    StepReport<double, 2, 2> rep;
    rep.alpha = s.alpha;
    rep.horizon = s.horizon;
    const auto terms = lemma3_terms(s.lemma3, rep);
    const double delta1 = terms.growth_factor * e0;
    const double gT = std::pow(gamma, s.horizon);
    const double exact_gap = (cost.w_q * gamma * (1 - gT) / (1 - gamma) + cost.w_phi * gT) * e0;
    std::vector<double> real(static_cast<std::size_t>(s.samples)), nominal(real.size());
    std::vector<double> real_total(real.size()), nominal_total(real.size()), lr_gap(real.size());
    for (int n = 0; n < s.samples; ++n) {
      const auto r = augmented_rollout(model, cost, fb, c, x0, xn0, Useq.data(), s.horizon, n, nullptr);
      real_total[static_cast<std::size_t>(n)] = r.real;
      nominal_total[static_cast<std::size_t>(n)] = r.nominal_open_loop;
      lr_gap[static_cast<std::size_t>(n)] = r.likelihood_ratio_gap;
      REQUIRE(r.likelihood_ratio_gap == Approx((r.real - r.real_state) - (r.nominal_open_loop - r.nominal_state)).margin(1e-9));
      REQUIRE(r.real_state - r.nominal_state <= delta1 * (1 + 1e-12) + 1e-12);
      if (linear) REQUIRE(r.real_state - r.nominal_state == Approx(exact_gap).epsilon(1e-9));
      // ||e_t|| / ||e_0|| = gamma^t; e_t = x_t - x*_t loses digits to cancellation as gamma^t falls,
      // and the t-th root of the estimate takes most of that back
      REQUIRE(r.contraction == Approx(gamma).epsilon(1e-5));
      const double shared_lr = r.nominal_open_loop - r.nominal_state;  // lambda (1-beta) sum 1/2 u^T S^-1 (u + 2 eps)
      real[static_cast<std::size_t>(n)] = r.real_state + shared_lr;
      nominal[static_cast<std::size_t>(n)] = r.nominal_state + shared_lr;
    }
    const double F_real = free_energy(real.data(), s.samples, s.lambda).value;
    const double F_nom = free_energy(nominal.data(), s.samples, s.lambda).value;
    INFO("trial " << trial << " T " << s.horizon << " gamma " << gamma);
    REQUIRE(F_real <= F_nom + delta1 * (1 + 1e-12) + 1e-9);
    // The estimates the controllers form: S^real carries the likelihood ratio of the mean u + k, the
    // nominal open-loop cost that of u. Their difference is bounded by delta_1 plus the weighted
    // likelihood-ratio gap (Jensen, docs/lemma3.md Step 4), and not by delta_1 alone.
    const double F_real_total = free_energy(real_total.data(), s.samples, s.lambda).value;
    const double F_nom_total = free_energy(nominal_total.data(), s.samples, s.lambda).value;
    const double g_lr = weighted_likelihood_ratio_gap(nominal_total.data(), lr_gap.data(), s.samples, s.lambda);
    REQUIRE(F_real_total <= F_nom_total + delta1 * (1 + 1e-12) + g_lr + 1e-9 * (1 + std::abs(F_real_total)));
    lr_term_needed += F_real_total > F_nom_total + delta1 * (1 + 1e-12) + 1e-9 ? 1 : 0;
    if (linear) {
      // every rollout has the same gap, so the free energies differ by exactly that gap, and with q
      // after every step the growth factor is exact
      REQUIRE(F_real - F_nom == Approx(exact_gap).epsilon(1e-8));
      REQUIRE(delta1 == Approx(exact_gap).epsilon(1e-9));
    }
  }
  INFO("trials where F_MC(x) - F_MC(x*) exceeded delta_1 (the likelihood-ratio gap was needed): " << lr_term_needed);
  CHECK(lr_term_needed > 0);
}

TEST_CASE("Step phases shared by both back ends: shift, nominal trajectory, Tube-MPPI reset rule", "[rmppi][phases]") {
  std::mt19937_64 rng(20);
  std::normal_distribution<double> G(0.0, 1.0);
  const DIModel m = di_model();
  Settings<double, 2> s;
  s.control_lower = Vec<double, 2>::Constant(-1.5);
  s.control_upper = Vec<double, 2>::Constant(2.0);
  const auto c = rmppi::detail::make_constants(m, s);
  for (int trial = 0; trial < 50; ++trial) {
    const int T = 1 + static_cast<int>(rng() % 20);
    std::vector<Vec<double, 2>> U(static_cast<std::size_t>(T));
    for (auto& u : U) u = Vec<double, 2>(3.0 * G(rng), 3.0 * G(rng));
    const Vec<double, 2> fill(G(rng), G(rng));
    // Shift: in place, ascending, equals a rotation by one with the fill appended.
    std::vector<Vec<double, 2>> rotated = U;
    std::rotate(rotated.begin(), rotated.begin() + 1, rotated.end());
    rotated.back() = fill;
    std::vector<Vec<double, 2>> shifted = U;
    for (int t = 0; t < T; ++t) shifted[static_cast<std::size_t>(t)] = shifted_control(shifted.data(), t, T, fill);
    for (int t = 0; t < T; ++t) CHECK(shifted[static_cast<std::size_t>(t)] == rotated[static_cast<std::size_t>(t)]);
    // Nominal trajectory: x_{t+1} = x_t + dt (f(x_t) + B u_t) with u_t clamped to the box (the
    // double integrator's Euler step written out: p += dt v, v += dt u).
    const Vec<double, 4> x0(G(rng), G(rng), G(rng), G(rng));
    std::vector<Vec<double, 4>> xs(static_cast<std::size_t>(T) + 1);
    nominal_trajectory(m, c, x0, U.data(), T, xs.data());
    Vec<double, 4> x = x0;
    CHECK(xs[0] == x0);
    for (int t = 0; t < T; ++t) {
      const Vec<double, 2> u = U[static_cast<std::size_t>(t)].cwiseMax(Vec<double, 2>::Constant(-1.5)).cwiseMin(Vec<double, 2>::Constant(2.0));
      Vec<double, 4> xn;
      xn << x(0) + m.dt * x(2), x(1) + m.dt * x(3), x(2) + m.dt * u(0), x(3) + m.dt * u(1);
      x = xn;
      CHECK((xs[static_cast<std::size_t>(t) + 1] - x).norm() <= 1e-12 * (1.0 + x.norm()));
    }
  }
  // Tube-MPPI's rule: reset exactly when F_real - F_nominal < alpha (strict).
  CHECK(tube_nominal_reset(10.0, 5.0, 5.5));
  CHECK_FALSE(tube_nominal_reset(10.0, 5.0, 5.0));
  CHECK_FALSE(tube_nominal_reset(10.0, 5.0, 4.0));
  CHECK(tube_nominal_reset(-3.0, 5.0, 0.0));
}

TEST_CASE("scalar_cast of models, costs and feedback providers copies every field", "[rmppi][settings]") {
  // Values exact in float, so a double -> float -> double round trip must return them unchanged.
  DIModel m = di_model(0.0625);
  m.system.position_limit = 7.5;
  m.system.velocity_limit = 3.25;
  m.system.acceleration_limit = 12.5;
  const DIModel mb = scalar_cast<double>(scalar_cast<float>(m));
  static_assert(std::is_same_v<decltype(scalar_cast<float>(m)), DiscretizedSystem<DoubleIntegrator<float>, ForwardEuler>>);
  CHECK(mb.dt == m.dt);
  CHECK(mb.system.position_limit == 7.5);
  CHECK(mb.system.velocity_limit == 3.25);
  CHECK(mb.system.acceleration_limit == 12.5);
  // The float model steps like the double one (to float precision).
  const State4 x(1.5, -0.5, 0.25, 2.0);
  const Control2 u(0.5, -1.0);
  CHECK((scalar_cast<float>(m).step(x.cast<float>(), u.cast<float>()).cast<double>() - m.step(x, u)).norm() < 1e-6);

  CircleCost<double> c;
  c.radius = 2.5;
  c.half_width = 0.375;
  c.target_speed = 1.5;
  c.speed_weight = 2;
  c.track_weight = 12;
  c.crash_weight = 500;
  c.soft_fraction = 0.625;
  c.terminal_weight = 4;
  c.robust = true;
  const CircleCost<double> cb = scalar_cast<double>(scalar_cast<float>(c));
  CHECK(cb.radius == c.radius);
  CHECK(cb.half_width == c.half_width);
  CHECK(cb.target_speed == c.target_speed);
  CHECK(cb.speed_weight == c.speed_weight);
  CHECK(cb.track_weight == c.track_weight);
  CHECK(cb.crash_weight == c.crash_weight);
  CHECK(cb.soft_fraction == c.soft_fraction);
  CHECK(cb.terminal_weight == c.terminal_weight);
  CHECK(cb.robust);
  CHECK(cb.state_cost(x) == c.state_cost(x));

  QuadraticTrackingCost<double, 4> q;
  q.Q = Vec<double, 4>(1, 2, 3, 4).asDiagonal();
  q.Qf = 0.5 * q.Q;
  q.x_ref = State4(1, 2, 3, 4);
  const auto qb = scalar_cast<double>(scalar_cast<float>(q));
  CHECK(qb.Q == q.Q);
  CHECK(qb.Qf == q.Qf);
  CHECK(qb.x_ref == q.x_ref);
  const std::vector<State4> ref(3, State4::Zero());
  q.reference = ref.data();
  q.reference_length = 3;
  CHECK_THROWS_WITH(scalar_cast<float>(q), Catch::Matchers::Contains("reference"));

  IlqgTrackingFeedback<DIModel> fb;
  fb.model = m;
  fb.Q = Vec<double, 4>(5, 6, 0.5, 0.25).asDiagonal();
  fb.R = Vec<double, 2>(0.125, 0.75).asDiagonal();
  fb.Qf = 2 * fb.Q;
  const auto fbb = scalar_cast<double>(scalar_cast<float>(fb));
  static_assert(std::is_same_v<decltype(fbb), const IlqgTrackingFeedback<DIModel>>);
  CHECK(fbb.model.dt == m.dt);
  CHECK(fbb.Q == fb.Q);
  CHECK(fbb.R == fb.R);
  CHECK(fbb.Qf == fb.Qf);
  static_assert(std::is_same_v<decltype(scalar_cast<float>(FixedFeedback<NoFeedback<DIModel>>{})),
                               FixedFeedback<NoFeedback<DiscretizedSystem<DoubleIntegrator<float>, ForwardEuler>>>>);
  // The other systems of systems/ round-trip too.
  Manchester3<double> m3;
  m3.state_limit = 8.5;
  m3.control_limit = 50;
  CHECK(scalar_cast<double>(scalar_cast<float>(m3)).state_limit == 8.5);
  CHECK(scalar_cast<double>(scalar_cast<float>(m3)).control_limit == 50);
  Pvtol<double> pv;
  pv.mass = 0.5;
  pv.vz_limit = 1.5;
  CHECK(scalar_cast<double>(scalar_cast<float>(pv)).mass == 0.5);
  CHECK(scalar_cast<double>(scalar_cast<float>(pv)).vz_limit == 1.5);
  KinematicCar<double> car;
  car.speed_min = 0.5;
  car.speed_max = 2.5;
  CHECK(scalar_cast<double>(scalar_cast<float>(car)).speed_min == 0.5);
  CHECK(scalar_cast<double>(scalar_cast<float>(car)).speed_max == 2.5);
  FlexibleLink<double> link;
  link.stiffness = 50;
  link.torque_limit = 20;
  CHECK(scalar_cast<double>(scalar_cast<float>(link)).stiffness == 50);
  CHECK(scalar_cast<double>(scalar_cast<float>(link)).torque_limit == 20);
  CHECK(scalar_cast<float>(2.5) == 2.5f);
}
