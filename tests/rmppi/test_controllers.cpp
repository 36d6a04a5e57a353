// RMPPI's Algorithm 2 against an independent re-implementation, the degenerate case where RMPPI
// is MPPI, nominal state propagation (Algorithm 3), Tube-MPPI's reset rule, reproducibility.
#include <algorithm>
#include <limits>

#include <catch2/catch.hpp>

#include "rmppi_test_helpers.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;
using namespace ccmkit::rmppi::test;

namespace {
using QCost = QuadraticTrackingCost<double, 4>;

QCost tracking_cost() {
  QCost c;
  c.Q = Vec<double, 4>(4.0, 4.0, 0.4, 0.4).asDiagonal();
  c.Qf = Vec<double, 4>(10.0, 10.0, 1.0, 1.0).asDiagonal();
  c.x_ref = state(1.0, 0.5, 0.0, 0.0);
  return c;
}

Control2 clamp2(const Control2& u, double lo, double hi) { return u.cwiseMax(Control2::Constant(lo)).cwiseMin(Control2::Constant(hi)); }
}  // namespace

TEST_CASE("RMPPI Algorithm 2 matches an independent implementation (gains, control cost, mixing active)", "[rmppi][ais]") {
  const DIModel model = di_model(0.05);
  const QCost cost = tracking_cost();
  Settings<double, 2> s;
  s.samples = 256;
  s.horizon = 15;
  s.lambda = 0.8;
  s.beta = 0.3;
  s.sigma << 1.2, 0.4, 0.4, 0.9;
  s.alpha = 54.0;  // about the median of S^ here
  s.control_lower = Control2::Constant(-4);
  s.control_upper = Control2::Constant(4);
  s.seed = 77;
  s.lemma3.lipschitz_running = 2.0;
  s.lemma3.lipschitz_terminal = 3.0;
  s.lemma3.gamma = 0.0;  // estimate from the rollouts
  const int T = s.horizon, N = s.samples;
  // Time-varying gains with cross-coupling between the two control channels, so that a wrong
  // time index, a transposed gain or a mixed-up channel changes the costs.
  ConstantGains gains(6.0, 3.0, T);
  for (int t = 0; t < T; ++t) {
    Gain& K = gains.gains[static_cast<std::size_t>(t)];
    K *= 1.0 + 0.05 * t;
    K(0, 1) = 0.7 - 0.02 * t;
    K(1, 2) = -0.4;
    K(0, 3) = 0.3;
  }
  Rmppi<DIModel, QCost, ConstantGains> rmppi(model, cost, s, gains);
  std::vector<Control2> U0(static_cast<std::size_t>(T));
  for (int t = 0; t < T; ++t) U0[static_cast<std::size_t>(t)] = Control2(0.5 - 0.1 * t, 0.8);
  rmppi.set_control_sequence(U0);
  const State4 x0 = state(-0.4, 0.3, 0.8, -0.5), xn0 = state(-0.1, 0.1, 0.2, 0.1);
  rmppi.set_nominal_state(xn0);
  const auto rep = rmppi.step(x0);

  // Noise: regenerate from the Philox stream with Eigen's Cholesky factor.
  const Eigen::Matrix2d L = s.sigma.llt().matrixL();
  const auto& eps = rmppi.last_noise();
  for (int n = 0; n < N; n += 17)
    for (int t = 0; t < T; ++t)
      REQUIRE((eps[static_cast<std::size_t>(n * T + t)] - L * standard_normal<Control2>(NoiseKey{77, 0, 0}, n, t)).norm() < 1e-12);

  const Eigen::Matrix2d Si = s.sigma.inverse();
  const double c = s.lambda * (1 - s.beta);
  std::vector<double> S_real(static_cast<std::size_t>(N)), S_nom(static_cast<std::size_t>(N)), S_open(static_cast<std::size_t>(N));
  int mixing_active = 0, mixing_clipped = 0;
  double gamma_ref = -1;
  const auto& aug = rmppi.last_augmented_costs();
  for (int n = 0; n < N; ++n) {
    State4 x = x0, xs = xn0;
    double S = 0, Sh = 0, Sr = 0, lr = 0, g = 0;
    for (int t = 0; t < T; ++t) {
      const Control2 e = eps[static_cast<std::size_t>(n * T + t)];
      const Control2 u = U0[static_cast<std::size_t>(t)];
      const Control2 k = gains.gains[static_cast<std::size_t>(t)] * (x - xs);
      x = model.step(x, clamp2(u + k + e, -4, 4));
      xs = model.step(xs, clamp2(u + e, -4, 4));
      Sh += cost.running(x, t + 1) + 0.5 * c * k.dot(Si * k);
      S += cost.running(xs, t + 1);
      Sr += cost.running(x, t + 1) + 0.5 * c * (u + k).dot(Si * (u + 2 * e + k));
      lr += 0.5 * s.lambda * (u.dot(Si * u) + 2 * u.dot(Si * e));
      g = std::max(g, std::pow((x - xs).norm() / (x0 - xn0).norm(), 1.0 / (t + 1)));
    }
    Sh += cost.terminal(x);
    S += cost.terminal(xs);
    Sr += cost.terminal(x);
    const double Sn = 0.5 * S + 0.5 * std::max(std::min(Sh, s.alpha), S) + lr;
    if (std::min(Sh, s.alpha) > S) ++mixing_active;
    if (Sh > s.alpha) ++mixing_clipped;
    gamma_ref = std::max(gamma_ref, g);
    const auto& a = aug[static_cast<std::size_t>(n)];
    REQUIRE(a.nominal_state == Approx(S).epsilon(1e-12));
    REQUIRE(a.hat == Approx(Sh).epsilon(1e-12));
    REQUIRE(a.real == Approx(Sr).epsilon(1e-12));
    REQUIRE(a.nominal == Approx(Sn).epsilon(1e-12));
    S_real[static_cast<std::size_t>(n)] = Sr;
    S_nom[static_cast<std::size_t>(n)] = Sn;
    S_open[static_cast<std::size_t>(n)] = S + (1 - s.beta) * lr;
  }
  INFO("mixing active in " << mixing_active << ", clipped at alpha in " << mixing_clipped << " of " << N);
  // S ~ 36-40, S^ ~ 50-58 here: the max picks min(S^, alpha) for every sample and alpha clips
  // part of them (the other branch of the max is covered by the Lemma 1 property test).
  CHECK(mixing_active > N / 10);
  CHECK(mixing_clipped > N / 10);
  CHECK(mixing_clipped < N - N / 10);

  // Weights, applied control (pre-update U_0 + feedback + real-weighted noise), sequence update.
  auto weights = [&](const std::vector<double>& S) {
    const double m = *std::min_element(S.begin(), S.end());
    std::vector<double> w(S.size());
    double sum = 0;
    for (std::size_t i = 0; i < S.size(); ++i) sum += (w[i] = std::exp(-(S[i] - m) / s.lambda));
    for (auto& wi : w) wi /= sum;
    return w;
  };
  auto fe = [&](const std::vector<double>& S) {
    double sum = 0;
    for (double v : S) sum += std::exp(-v / s.lambda);
    return -s.lambda * std::log(sum / double(S.size()));
  };
  const auto w_real = weights(S_real), w_nom = weights(S_nom);
  Control2 d0 = Control2::Zero();
  for (int n = 0; n < N; ++n) d0 += w_real[static_cast<std::size_t>(n)] * eps[static_cast<std::size_t>(n * T)];
  const Control2 u_expect = clamp2(U0[0] + gains.gains[0] * (x0 - xn0) + d0, -4, 4);
  CHECK((rep.u_applied - u_expect).norm() < 1e-10);
  for (int t = 0; t < T; ++t) {
    Control2 d = Control2::Zero();
    for (int n = 0; n < N; ++n) d += w_nom[static_cast<std::size_t>(n)] * eps[static_cast<std::size_t>(n * T + t)];
    REQUIRE((rmppi.control_sequence()[static_cast<std::size_t>(t)] - clamp2(U0[static_cast<std::size_t>(t)] + d, -4, 4)).norm() < 1e-10);
  }
  CHECK(rep.free_energy_real == Approx(fe(S_real)).epsilon(1e-10));
  CHECK(rep.free_energy_nominal == Approx(fe(S_open)).epsilon(1e-10));
  CHECK(rep.candidate == -1);  // no propagation on the step after set_nominal_state

  // Lemma 3 right-hand side from its inputs.
  CHECK(rmppi.gamma_estimate() == Approx(gamma_ref).epsilon(1e-12));
  const double gT = std::pow(gamma_ref, T);
  const double growth = 3.0 * gT + 2.0 * gamma_ref * (1 - gT) / (1 - gamma_ref);  // sum_{t=1}^{T} gamma^t
  const double DF = (model.step(x0, rep.u_applied) - x0).norm() + (xn0 - x0).norm();
  const double E = 3 * std::max(rep.std_error_real, rep.std_error_nominal);
  CHECK(rep.contraction_estimate == Approx(gamma_ref).epsilon(1e-12));
  CHECK(rep.alpha == s.alpha);
  CHECK(rep.horizon == T);
  const Lemma3Diagnostics<double> diagnostics(s.lemma3);
  const Lemma3Terms<double> l3 = diagnostics.evaluate(rep);
  CHECK(l3.growth_factor == Approx(growth).epsilon(1e-12));
  CHECK(l3.d_f == Approx(DF).epsilon(1e-12));
  CHECK(l3.rhs == Approx(s.alpha - rep.free_energy_nominal + 2 * E + growth * DF).epsilon(1e-12));
  // the proof's form subtracts the real state's estimate instead of the nominal's
  CHECK(l3.alpha_minus_free_energy_real == Approx(s.alpha - rep.free_energy_real).epsilon(1e-12));
  CHECK(l3.rhs_proof == Approx(s.alpha - rep.free_energy_real + 2 * E + growth * DF).epsilon(1e-12));
  CHECK(l3.rhs - l3.rhs_proof == Approx(rep.free_energy_real - rep.free_energy_nominal).epsilon(1e-9));
}

TEST_CASE("RMPPI reduces to MPPI: beta = 0, x = x*, no disturbance, candidates feasible (same noise)", "[rmppi][degenerate]") {
  // Conditions: (i) beta = 0, so S^real and S^nom carry the same likelihood-ratio weight lambda;
  // (ii) x_0 = x*_0 and no disturbance, so feedback is zero and real = nominal rollouts, S^ = S,
  // the mixed cost equals S; (iii) alpha so large that the candidates at x*_t = x_t pass, so the
  // propagation picks x_t with the shifted sequence, which is MPPI's shift. Same seed and stream.
  const DIModel model = di_model(0.02);
  CircleCost<double> cost;
  cost.robust = true;
  Settings<double, 2> s;
  s.samples = 200;
  s.horizon = 30;
  s.candidate_samples = 16;
  s.lambda = 2.0;
  s.sigma = 0.8 * Mat<double, 2, 2>::Identity();
  s.alpha = 1e12;
  s.control_lower = Control2::Constant(-6);
  s.control_upper = Control2::Constant(6);
  s.seed = 9;
  auto run = [&](double beta) {
    s.beta = beta;
    Mppi<DIModel, CircleCost<double>> mppi(model, cost, s);
    Rmppi<DIModel, CircleCost<double>, ConstantGains> rmppi(model, cost, s, ConstantGains(5.0, 4.0, s.horizon));
    State4 xm = state(2.0, 0.0, 0.0, 1.5), xr = xm;
    double max_du = 0;
    for (int k = 0; k < 15; ++k) {
      const auto rm = mppi.step(xm);
      const auto rr = rmppi.step(xr);
      max_du = std::max(max_du, (rm.u_applied - rr.u_applied).norm());
      if (k > 0 && beta == 0.0) {
        CHECK(rr.candidate >= (s.candidates - 1) / 2);
        CHECK((rr.x_nominal - xr).norm() < 1e-9);
      }
      xm = model.step(xm, rm.u_applied);
      xr = model.step(xr, rr.u_applied);
    }
    return max_du;
  };
  CHECK(run(0.0) < 1e-9);
  CHECK(run(0.5) > 1e-4);  // the beta condition is needed
}

TEST_CASE("Nominal state propagation: real state when all pass, least free energy when none does", "[rmppi][nsp]") {
  const DIModel model = di_model(0.05);
  const QCost cost = tracking_cost();
  Settings<double, 2> s;
  s.samples = 128;
  s.horizon = 20;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  s.beta = 0.2;
  s.seed = 3;
  const State4 x_start = state(-1.0, -0.5, 0.0, 0.0);
  const State4 x_kicked = state(-0.2, -1.4, 1.0, -0.8);
  auto make = [&](double alpha) {
    s.alpha = alpha;
    Rmppi<DIModel, QCost, ConstantGains> r(model, cost, s, ConstantGains(4.0, 3.0, s.horizon));
    r.step(x_start);
    return r;
  };
  SECTION("every candidate below alpha: the real state and the shifted sequence") {
    auto r = make(1e9);
    const auto U = r.control_sequence();
    const auto p = r.nominal_state_propagation(x_kicked);
    CHECK(p.chosen == 8);
    CHECK((p.x_nominal - x_kicked).norm() == 0.0);
    for (int t = 0; t + 1 < s.horizon; ++t) CHECK((p.sequence[static_cast<std::size_t>(t)] - U[static_cast<std::size_t>(t + 1)]).norm() == 0.0);
    CHECK(p.sequence.back().norm() == 0.0);
    // Geometry: p_0 = x*_{t-1}, p_4 = x*_t = step(x*_{t-1}, U_0), p_8 = x_t, evenly spaced.
    const State4 xp = r.nominal_state(), xprop = model.step(xp, U[0]);
    CHECK((p.candidates[0] - xp).norm() < 1e-14);
    CHECK((p.candidates[4] - xprop).norm() < 1e-14);
    CHECK((p.candidates[2] - 0.5 * (xp + xprop)).norm() < 1e-14);
    CHECK((p.candidates[6] - 0.5 * (xprop + x_kicked)).norm() < 1e-14);
    // F_0 from an independent loop over the candidate stream (1), unshifted U.
    double sum = 0;
    const Eigen::Matrix2d L = s.sigma.llt().matrixL(), Si = s.sigma.inverse();
    for (int j = 0; j < s.candidate_samples; ++j) {
      State4 x = xp;
      double S = 0;
      for (int t = 0; t < s.horizon; ++t) {
        const Control2 e = L * standard_normal<Control2>(NoiseKey{3, 1, 1}, j, t);
        const Control2 u = U[static_cast<std::size_t>(t)];
        x = model.step(x, u + e);
        S += cost.running(x, t + 1) + s.lambda * (1 - s.beta) * 0.5 * (u.dot(Si * u) + 2 * u.dot(Si * e));
      }
      S += cost.terminal(x);
      sum += std::exp(-S / s.lambda);
    }
    CHECK(p.free_energies[0] == Approx(-s.lambda * std::log(sum / s.candidate_samples)).epsilon(1e-10));
    // step() applies it and reports it.
    const auto rep = r.step(x_kicked);
    CHECK(rep.candidate == 8);
    CHECK(rep.nominal_reset);
    CHECK((rep.x_nominal - x_kicked).norm() == 0.0);
  }
  SECTION("no candidate below alpha: the candidate of least free energy, with its sequence") {
    auto r = make(1e-6);
    const auto U = r.control_sequence();
    const auto p = r.nominal_state_propagation(x_kicked);
    for (double F : p.free_energies) CHECK(F > 1e-6);
    const auto least = static_cast<int>(std::min_element(p.free_energies.begin(), p.free_energies.end()) - p.free_energies.begin());
    CHECK(p.chosen == least);
    CHECK((p.x_nominal - p.candidates[static_cast<std::size_t>(least)]).norm() == 0.0);
    // Candidate 0 keeps U; every other candidate takes the shifted sequence.
    for (int t = 0; t + 1 < s.horizon; ++t)
      CHECK((p.sequence[static_cast<std::size_t>(t)] - U[static_cast<std::size_t>(least == 0 ? t : t + 1)]).norm() == 0.0);
    const auto rep = r.step(x_kicked);
    CHECK(rep.candidate == least);
    CHECK((rep.x_nominal - p.candidates[static_cast<std::size_t>(least)]).norm() == 0.0);
  }
  SECTION("choose_nominal_candidate: feasible nearest, else least free energy, NaN never chosen") {
    const Eigen::Vector2d a(0, 0), b(1, 0), x(2, 0);  // candidates 0..4 at 0, 0.5, 1, 1.5, 2
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double F1[5] = {1, 2, 3, 4, 5};
    CHECK(choose_nominal_candidate(F1, 5, 3.5, a, b, x) == 2);   // 0..2 pass, 2 nearest x
    CHECK(choose_nominal_candidate(F1, 5, 0.5, a, b, x) == 0);   // none passes, 0 least
    const double F2[5] = {nan, 9, 7, 8, 7};
    CHECK(choose_nominal_candidate(F2, 5, 1.0, a, b, x) == 2);   // none passes; first of the ties
    CHECK(choose_nominal_candidate(F2, 5, 8.0, a, b, x) == 4);   // 2 and 4 pass, 4 is x
    const double F3[3] = {nan, nan, nan};
    CHECK(choose_nominal_candidate(F3, 3, 1.0, a, b, x) == 2);   // nothing usable: the real state
  }
  SECTION("threshold between the candidates' free energies: the feasible candidate closest to x") {
    auto r = make(1e9);
    const auto p_all = r.nominal_state_propagation(x_kicked);
    std::vector<double> F = p_all.free_energies;
    std::sort(F.begin(), F.end());
    const double alpha = 0.5 * (F[3] + F[4]);  // about half of the candidates pass
    Rmppi<DIModel, QCost, ConstantGains> r2 = make(alpha);
    const auto p = r2.nominal_state_propagation(x_kicked);
    int expect = -1;
    double best = 1e300;
    for (int i = 0; i < s.candidates; ++i)
      if (p.free_energies[static_cast<std::size_t>(i)] <= alpha && (p.candidates[static_cast<std::size_t>(i)] - x_kicked).norm() < best) {
        best = (p.candidates[static_cast<std::size_t>(i)] - x_kicked).norm();
        expect = i;
      }
    REQUIRE(expect >= 0);
    CHECK(p.chosen == expect);
    CHECK(p.free_energies[static_cast<std::size_t>(p.chosen)] <= alpha);
  }
}

TEST_CASE("Tube-MPPI resets the nominal state when and only when F(x) - F(x*) < alpha", "[rmppi][tube]") {
  const DIModel model = di_model(0.02);
  CircleCost<double> cost;
  Settings<double, 2> s = circle_settings();
  s.samples = 128;
  s.alpha = 20.0;
  s.control_lower = Control2::Constant(-8);
  s.control_upper = Control2::Constant(8);
  TubeMppi<DIModel, CircleCost<double>, ConstantGains> tube(model, cost, s, ConstantGains(4.0, 3.0, s.horizon));
  std::mt19937_64 rng(4);
  std::normal_distribution<double> g(0, 1);
  State4 x = state(2.0, 0.0, 0.0, 2.0);
  int resets = 0, keeps = 0;
  for (int k = 0; k < 300; ++k) {
    if (k % 15 == 7) x.tail<2>() += 1.5 * normal2(g, rng);  // velocity kick
    const auto r = tube.step(x);
    REQUIRE(r.nominal_reset == (r.free_energy_real - r.free_energy_nominal < s.alpha));
    if (k == 0) CHECK(r.nominal_reset);  // x* = x at start: difference 0 < alpha
    if (r.nominal_reset) {
      ++resets;
      REQUIRE((r.x_nominal - x).norm() == 0.0);
      REQUIRE((r.u_applied - clamp2(r.u_applied, -8, 8)).norm() == 0.0);
    } else {
      ++keeps;
      REQUIRE((r.x_nominal - x).norm() > 0.0);
    }
    x = model.step(x, r.u_applied);
  }
  INFO("resets " << resets << " keeps " << keeps);
  CHECK(resets > 10);
  CHECK(keeps > 10);
}

TEST_CASE("Runs are reproducible and independent of the thread count", "[rmppi][threads]") {
  const DIModel model = di_model(0.02);
  CircleCost<double> cost;
  cost.robust = true;
  Settings<double, 2> s;
  s.samples = 100;
  s.horizon = 25;
  s.candidate_samples = 10;
  s.alpha = 200;
  s.seed = 1234;
  auto run = [&](int threads) {
    s.threads = threads;
    Rmppi<DIModel, CircleCost<double>, ConstantGains> r(model, cost, s, ConstantGains(5.0, 4.0, s.horizon));
    State4 x = state(2.0, 0.0, 0.0, 2.0);
    std::vector<double> trace;
    for (int k = 0; k < 12; ++k) {
      if (k == 5) x(2) += 2.0;
      const auto rep = r.step(x);
      trace.insert(trace.end(), {rep.u_applied(0), rep.u_applied(1), rep.free_energy_real, rep.free_energy_nominal,
                                 double(rep.candidate), rep.contraction_estimate, rep.step_distance});
      x = model.step(x, rep.u_applied);
    }
    return trace;
  };
  const auto a = run(1), b = run(2), c = run(1);
  CHECK(a == b);
  CHECK(a == c);
}
