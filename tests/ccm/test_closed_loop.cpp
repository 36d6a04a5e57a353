// Closed-loop validation of the CCM feedback laws (issue 3): continuous-time closed loop
// integrated with RK4 (small dt, the feedback recomputed in every stage, warm-started geodesics),
// from >= 100 random initial errors whose trajectories stay in the metric's region:
//   E(t) <= E(0) exp(-2 lambda t) (1 + tol),   ||e(t)|| <= sqrt(w_upper / w_lower) exp(-lambda t) ||e(0)|| sqrt(1 + tol).
// tol is derived from the geodesic accuracy (struct Accuracy below): against a degree-8 reference,
// the relative energy error (E(t)/E(0) off by ~2x that) and the relative error of the
// first-variation rate a + b^T k the min-norm law relies on (integrated over the horizon). Plus 1e-4
// for the RK4 error of the non-smooth closed loop. The test asserts tol <= 2 %.

#include <catch2/catch.hpp>
#include <random>
#include <vector>

#include "ccmkit/ccm/ccm_conditions.hpp"
#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/systems/cart_pendulum.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "metric_fixtures.hpp"
#include "test_utils.hpp"

using namespace ccmkit;

namespace {
const double kHorizon = 4.0;  // [s] of the Manchester-3 runs (E falls by e^-4 for lambda = 0.5)

struct Trace {
  std::vector<double> t, E, err;
  std::vector<Eigen::VectorXd> x, xn;  // sampled states for the accuracy check
  std::vector<double> ts;
  bool inside = true;
  bool all_valid = true;
  bool any_saturated = false;
  int max_iterations = 0;
};

// Joint RK4 of (x, x_nom): x' = f(x) + B(x)(u_nom(t) + k(x, x_nom, u_nom(t))), x_nom' = f(x_nom) + B(x_nom) u_nom(t).
template <class Sys, class FB, class UNom>
Trace simulate(const Sys& sys, const FB& fb, typename Sys::State x, typename Sys::State xn, UNom u_nom, double T,
               double dt, const typename Sys::State& region_lo, const typename Sys::State& region_hi, int sample_every) {
  using State = typename Sys::State;
  Trace tr;
  typename FB::Geodesic warm;
  const int steps = int(std::lround(T / dt));
  auto inside = [&](const State& z) { return (z.array() >= region_lo.array()).all() && (z.array() <= region_hi.array()).all(); };
  auto deriv = [&](double t, const State& xs, const State& xns, State& dx, State& dxn, bool record) {
    const typename Sys::Control u = u_nom(t);
    const auto r = fb.compute(xs, xns, u, &warm);
    tr.all_valid = tr.all_valid && r.valid;
    tr.any_saturated = tr.any_saturated || r.saturated;
    tr.max_iterations = std::max(tr.max_iterations, r.geodesic_iterations);
    if (record) {
      tr.t.push_back(t);
      tr.E.push_back(r.energy);
      tr.err.push_back((xs - xns).norm());
    }
    dx = sys.f(xs) + sys.B(xs) * (u + r.k);
    dxn = sys.f(xns) + sys.B(xns) * u;
  };
  for (int n = 0; n <= steps; ++n) {
    const double t = n * dt;
    tr.inside = tr.inside && inside(x) && inside(xn);
    if (n % sample_every == 0) {
      tr.x.push_back(x);
      tr.xn.push_back(xn);
      tr.ts.push_back(t);
    }
    State k1, k1n, k2, k2n, k3, k3n, k4, k4n;
    deriv(t, x, xn, k1, k1n, true);
    if (n == steps) break;
    deriv(t + 0.5 * dt, State(x + 0.5 * dt * k1), State(xn + 0.5 * dt * k1n), k2, k2n, false);
    deriv(t + 0.5 * dt, State(x + 0.5 * dt * k2), State(xn + 0.5 * dt * k2n), k3, k3n, false);
    deriv(t + dt, State(x + dt * k3), State(xn + dt * k3n), k4, k4n, false);
    x += dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    xn += dt / 6 * (k1n + 2 * k2n + 2 * k3n + k4n);
  }
  return tr;
}

struct Summary {
  int kept = 0;
  double worst_energy_ratio = 0;  // max_t E(t) / (E(0) exp(-2 lambda t))
  double worst_error_ratio = 0;   // max_t ||e(t)|| / (sqrt(wu/wl) exp(-lambda t) ||e(0)||)
};

void accumulate(Summary& s, const Trace& tr, double lambda, double cond) {
  ++s.kept;
  const double E0 = tr.E.front(), e0 = tr.err.front();
  for (std::size_t i = 0; i < tr.t.size(); ++i) {
    const double bound = E0 * std::exp(-2 * lambda * tr.t[i]);
    if (bound > 1e-14 * E0) s.worst_energy_ratio = std::max(s.worst_energy_ratio, tr.E[i] / bound);
    const double ebound = std::sqrt(cond) * std::exp(-lambda * tr.t[i]) * e0;
    if (ebound > 1e-7 * e0) s.worst_error_ratio = std::max(s.worst_error_ratio, tr.err[i] / ebound);
  }
}

// Accuracy of the feedback's geodesic (degree 3, 8 nodes) against a degree-8, 17-node reference:
//  energy: max |E - E_ref| / E_ref (E(t)/E(0) is then off by at most ~2 energy);
//  rate:   max |(a_ref + b_ref^T k) - (a + b^T k)| / (2 lambda E) for the applied k, i.e. the
//          relative error of the first-variation formula the law relies on; integrated over the
//          horizon T it allows E(t) <= E(0) exp(-2 lambda t (1 - rate)), a factor exp(2 lambda rate T).
struct Accuracy {
  double energy = 0;
  double rate = 0;
  double tolerance(double lambda, double T) const { return 2 * energy + std::expm1(2 * lambda * rate * T) + 1e-4; }
};

template <class Sys, class Metric>
ccm::CcmFeedback<Sys, Metric::kMaxTerms, 8, 17> reference_feedback(const Sys& sys, const Metric& metric,
                                                                    const ccm::CcmFeedbackSettings& fs) {
  ccm::GeodesicSettings ref;
  ref.degree = 8;
  ref.nodes = 17;
  return ccm::CcmFeedback<Sys, Metric::kMaxTerms, 8, 17>(sys, metric, ref, fs);
}

template <class FB, class Ref, class State, class Control>
void geodesic_accuracy(const FB& fb, const Ref& ref, const State& x, const State& xn, const Control& u, Accuracy& acc) {
  const auto r = fb.compute(x, xn, u);
  const auto rr = ref.compute(x, xn, u);
  if (!(rr.energy > 1e-20)) return;
  acc.energy = std::max(acc.energy, std::abs(r.energy - rr.energy) / rr.energy);
  const double predicted = r.rate_without_feedback + r.rate_gradient.dot(r.k_unsaturated);
  const double reference = rr.rate_without_feedback + rr.rate_gradient.dot(r.k_unsaturated);
  acc.rate = std::max(acc.rate, std::abs(reference - predicted) / (2 * fb.lambda() * rr.energy));
}

std::string manchester3_metric_path() { return std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json"; }

}  // namespace

TEST_CASE("closed loop, double integrator, published constant metric (lambda = 0.8)", "[ccm][closed_loop]") {
  const DoubleIntegrator<double> sys;
  const double lambda = 0.8;
  auto metric = ccm::published_double_integrator_metric(lambda);
  // rho for the integral law from the closed form of the rho-form condition for this W:
  // rho >= 2 lambda c + (c + 2 lambda b)^2 / (2 |b + lambda a|) = 16.76; take 20 and check it.
  metric.has_rho = true;
  metric.rho_basis.n_terms = 1;
  metric.rho_coefficient[0] = 20.0;
  const Eigen::Vector4d xany(0.3, 0.1, -0.2, 0.5);
  REQUIRE(ccm::max_symmetric_eigenvalue(ccm::rho_form_matrix(sys, metric, xany, lambda)) <= 0.0);
  REQUIRE(ccm::max_symmetric_eigenvalue(ccm::c1_matrix(sys, metric, xany, lambda)) < 0.0);
  const double wl = metric.w_lower, wu = metric.w_upper;
  // Constant metric: geodesics are exact straight lines (no geodesic error), so tol is the RK4 part only.
  const double tol = 1e-4;
  for (auto law : {ccm::CcmLaw::MinNorm, ccm::CcmLaw::Integral}) {
    ccm::CcmFeedbackSettings fs;
    fs.law = law;
    fs.saturate = false;  // the guarantee is for the loop without input limits
    const ccm::CcmFeedback<DoubleIntegrator<double>, 1> fb(sys, metric, {}, fs);
    std::mt19937_64 rng(41);
    Summary s;
    auto u_nom = [](double t) { return Eigen::Vector2d(std::sin(t), 0.5 * std::cos(0.7 * t)); };
    for (int trial = 0; trial < 100; ++trial) {
      const Eigen::Vector4d e0 = test::uniform_in_box(rng, Eigen::Vector4d(Eigen::Vector4d::Constant(-1)), Eigen::Vector4d(Eigen::Vector4d::Constant(1)));
      const auto tr = simulate(sys, fb, Eigen::Vector4d(e0), Eigen::Vector4d(Eigen::Vector4d::Zero()), u_nom, 3.0, 0.02,
                               sys.state_lower(), sys.state_upper(), 1000000);
      REQUIRE(tr.inside);
      REQUIRE(tr.all_valid);
      accumulate(s, tr, lambda, wu / wl);
    }
    INFO("law " << int(law) << " worst E ratio " << s.worst_energy_ratio << " worst error ratio " << s.worst_error_ratio);
    REQUIRE(s.kept >= 100);
    REQUIRE(s.worst_energy_ratio <= 1 + tol);
    REQUIRE(s.worst_error_ratio <= std::sqrt(1 + tol));
  }
}

TEST_CASE("closed loop, Manchester-3, certified polynomial metric (offline/metrics/manchester3.json)", "[ccm][closed_loop]") {
  const Manchester3<double> sys;
  const auto data = ccm::load_metric_file(manchester3_metric_path(), ccm::signature_of<Manchester3<double>>());
  REQUIRE(data.certificate.worst_margin >= 0.0);
  const auto metric = ccm::to_polynomial_metric<double, 3, 8>(data);
  const double lambda = data.lambda;
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  ccm::GeodesicSettings gs;  // degree 3, 8 nodes (the benchmark setting)
  const ccm::CcmFeedback<Manchester3<double>, 8> fb(sys, metric, gs, fs);
  const auto reference = reference_feedback(sys, metric, fs);

  std::mt19937_64 rng(42);
  Summary s;
  Accuracy acc;
  int rejected = 0;
  auto u_nom = [](double t) { return Eigen::Matrix<double, 1, 1>(0.3 * std::sin(0.8 * t)); };
  const Eigen::Vector3d elo = Eigen::Vector3d::Constant(-0.6), ehi = Eigen::Vector3d::Constant(0.6);
  for (int trial = 0; s.kept < 100 && trial < 200; ++trial) {
    const Eigen::Vector3d xn0 = test::uniform_in_box(rng, Eigen::Vector3d(Eigen::Vector3d::Constant(-0.3)), Eigen::Vector3d(Eigen::Vector3d::Constant(0.3)));
    const Eigen::Vector3d e0 = test::uniform_in_box(rng, elo, ehi);
    const auto tr = simulate(sys, fb, Eigen::Vector3d(xn0 + e0), xn0, u_nom, kHorizon, 0.01, metric.region_lower,
                             metric.region_upper, 100);
    if (!tr.inside) {
      ++rejected;
      continue;
    }
    REQUIRE(tr.all_valid);
    accumulate(s, tr, lambda, data.w_upper / data.w_lower);
    for (std::size_t i = 0; i < tr.x.size(); ++i)
      geodesic_accuracy(fb, reference, Eigen::Vector3d(tr.x[i]), Eigen::Vector3d(tr.xn[i]), u_nom(tr.ts[i]), acc);
  }
  const double tol = acc.tolerance(lambda, kHorizon);
  INFO("kept " << s.kept << " rejected " << rejected << " delta " << acc.energy << " delta_rate " << acc.rate << " tol " << tol << " worst E ratio "
               << s.worst_energy_ratio << " worst error ratio " << s.worst_error_ratio);
  REQUIRE(s.kept >= 100);
  REQUIRE(tol <= 0.02);
  REQUIRE(s.worst_energy_ratio <= 1 + tol);
  REQUIRE(s.worst_error_ratio <= std::sqrt(1 + tol));
  WARN("Manchester-3 min-norm: kept " << s.kept << ", tol " << tol << ", worst E(t)/(E0 e^{-2 lambda t}) "
                                      << s.worst_energy_ratio << ", worst error ratio " << s.worst_error_ratio);
}

TEST_CASE("closed loop, Manchester-3, integral law with rho certified on a dense grid of |x_i| <= 1", "[ccm][closed_loop]") {
  const Manchester3<double> sys;
  const auto data = ccm::load_metric_file(manchester3_metric_path(), ccm::signature_of<Manchester3<double>>());
  auto metric = ccm::to_polynomial_metric<double, 3, 8>(data);
  const double lambda = data.lambda;
  // Constant rho, certified here: the rho-form matrix C(x) - rho B B^T must be <= 0 on a 31^3 grid
  // of the sub-box |x_i| <= 1. For the committed metric (certified on |x_i| <= 10) rho = 600 is the
  // smallest power-of-two multiple of 75 that passes on that grid (worst eigenvalue -0.6); 1200
  // leaves a margin of -2.5. Larger boxes need a much larger rho, which makes the law too stiff.
  metric.has_rho = true;
  metric.rho_basis.n_terms = 1;
  metric.rho_basis.n_dep = 0;
  metric.rho_coefficient[0] = 1200.0;
  const int n = 31;
  double worst = -1e300;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) {
        const Eigen::Vector3d x(-1 + 2.0 * i / (n - 1), -1 + 2.0 * j / (n - 1), -1 + 2.0 * k / (n - 1));
        worst = std::max(worst, ccm::max_symmetric_eigenvalue(ccm::rho_form_matrix(sys, metric, x, lambda)));
      }
  REQUIRE(worst <= 0.0);
  ccm::CcmFeedbackSettings fs;
  fs.law = ccm::CcmLaw::Integral;
  fs.saturate = false;
  const ccm::CcmFeedback<Manchester3<double>, 8> fb(sys, metric, {}, fs);
  const Eigen::Vector3d sub_lo = Eigen::Vector3d::Constant(-1.0), sub_hi = Eigen::Vector3d::Constant(1.0);
  const auto reference = reference_feedback(sys, metric, fs);
  std::mt19937_64 rng(43);
  Summary s;
  Accuracy acc;
  auto u_nom = [](double t) { return Eigen::Matrix<double, 1, 1>(0.2 * std::sin(0.8 * t)); };
  for (int trial = 0; s.kept < 100 && trial < 200; ++trial) {
    const Eigen::Vector3d xn0 = test::uniform_in_box(rng, Eigen::Vector3d(Eigen::Vector3d::Constant(-0.2)), Eigen::Vector3d(Eigen::Vector3d::Constant(0.2)));
    const Eigen::Vector3d e0 = test::uniform_in_box(rng, Eigen::Vector3d(Eigen::Vector3d::Constant(-0.3)), Eigen::Vector3d(Eigen::Vector3d::Constant(0.3)));
    const auto tr = simulate(sys, fb, Eigen::Vector3d(xn0 + e0), xn0, u_nom, kHorizon, 0.01, sub_lo, sub_hi, 100);
    if (!tr.inside) continue;
    REQUIRE(tr.all_valid);
    accumulate(s, tr, lambda, data.w_upper / data.w_lower);
    for (std::size_t i = 0; i < tr.x.size(); ++i)
      geodesic_accuracy(fb, reference, Eigen::Vector3d(tr.x[i]), Eigen::Vector3d(tr.xn[i]), u_nom(tr.ts[i]), acc);
  }
  const double tol = acc.tolerance(lambda, kHorizon);
  INFO("kept " << s.kept << " delta " << acc.energy << " delta_rate " << acc.rate << " tol " << tol << " worst E ratio " << s.worst_energy_ratio << " worst error ratio "
               << s.worst_error_ratio);
  REQUIRE(s.kept >= 100);
  REQUIRE(tol <= 0.02);
  REQUIRE(s.worst_energy_ratio <= 1 + tol);
  REQUIRE(s.worst_error_ratio <= std::sqrt(1 + tol));
  WARN("Manchester-3 integral: kept " << s.kept << ", tol " << tol << ", worst E ratio " << s.worst_energy_ratio
                                      << ", worst error ratio " << s.worst_error_ratio);
}

namespace {
// The cart pendulum with its input matrix frozen at the upright, B(x) = B(0): what a law that
// assumed a constant B would use. Only the feedback sees it; the simulated plant is the true one.
struct FrozenInputCartPendulum : CartPendulum<double> {
  InputMatrix B(const State& /*x*/) const { return CartPendulum<double>::B(State::Zero()); }
  StateMatrix dBu_dx(const State& /*x*/, const Control& /*u*/) const { return StateMatrix::Zero(); }
};
}  // namespace

TEST_CASE("closed loop, cart pendulum (state-dependent B), certified metric (offline/metrics/cart_pendulum.json)",
          "[ccm][closed_loop]") {
  // x' = f(x) + B(x)(u_nom + k), B(theta) = (0, -cos(theta) / l): the min-norm law uses B at the
  // actual and nominal states, which gives E(t) <= E(0) exp(-2 lambda t) (the metric's certified
  // lambda, the independent truth). The same law with B frozen at the upright misses the rate.
  using Sys = CartPendulum<double>;
  const Sys sys;
  const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/cart_pendulum.json",
                                          ccm::signature_of<Sys>());
  REQUIRE(data.certificate.worst_margin >= 0.0);
  const auto metric = ccm::to_polynomial_metric<double, 2, 8>(data);
  const double lambda = data.lambda;
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;  // the guarantee is for the loop without input limits
  const ccm::CcmFeedback<Sys, 8> fb(sys, metric, {}, fs);
  const auto reference = reference_feedback(sys, metric, fs);
  const ccm::CcmFeedback<FrozenInputCartPendulum, 8> frozen(FrozenInputCartPendulum{}, metric, {}, fs);
  // Nominal: theta_nom = 0.4 sin t, from inverting the dynamics, u_nom = (g sin theta + l theta'') / cos theta.
  auto u_nom = [&](double t) {
    const double th = 0.4 * std::sin(t);
    return Eigen::Matrix<double, 1, 1>((sys.gravity * std::sin(th) + sys.length * 0.4 * std::sin(t)) / std::cos(th));
  };
  const Eigen::Vector2d xn0(0.0, 0.4);
  const double T = 2.0;
  std::mt19937_64 rng(7);
  Summary s, sf;
  Accuracy acc;
  int rejected = 0;
  for (int trial = 0; s.kept < 100 && trial < 300; ++trial) {
    const Eigen::Vector2d e0 = test::uniform_in_box(rng, Eigen::Vector2d(-0.3, -0.6), Eigen::Vector2d(0.3, 0.6));
    const auto tr = simulate(sys, fb, Eigen::Vector2d(xn0 + e0), xn0, u_nom, T, 0.005, metric.region_lower,
                             metric.region_upper, 40);
    if (!tr.inside) {
      ++rejected;
      continue;
    }
    REQUIRE(tr.all_valid);
    accumulate(s, tr, lambda, data.w_upper / data.w_lower);
    for (std::size_t i = 0; i < tr.x.size(); ++i)
      geodesic_accuracy(fb, reference, Eigen::Vector2d(tr.x[i]), Eigen::Vector2d(tr.xn[i]), u_nom(tr.ts[i]), acc);
    const auto trf = simulate(sys, frozen, Eigen::Vector2d(xn0 + e0), xn0, u_nom, T, 0.005, metric.region_lower,
                              metric.region_upper, 1000000);
    if (trf.inside) accumulate(sf, trf, lambda, data.w_upper / data.w_lower);
  }
  const double tol = acc.tolerance(lambda, T);
  INFO("kept " << s.kept << " rejected " << rejected << " tol " << tol << " worst E ratio " << s.worst_energy_ratio
               << " (frozen B: " << sf.worst_energy_ratio << " over " << sf.kept << ")");
  REQUIRE(s.kept >= 100);
  REQUIRE(tol <= 0.02);
  REQUIRE(s.worst_energy_ratio <= 1 + tol);
  REQUIRE(s.worst_error_ratio <= std::sqrt(1 + tol));
  REQUIRE(sf.kept >= 50);
  CHECK(sf.worst_energy_ratio > 1 + 10 * tol);
}
