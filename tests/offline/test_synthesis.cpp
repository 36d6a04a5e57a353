// Synthesis end to end: double integrator against the published metrics and the closed-form optimum
// (docs/models.md sec. 1) on both back ends, small Manchester-3 passing verify on both back ends,
// the Killing condition (C2) imposed and certified, committed metrics re-verifying, bad settings.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/metric_io.hpp"
#include "ccmkit/offline/presets.hpp"
#include "ccmkit/offline/synthesis.hpp"

using namespace ccmkit::offline;
namespace ccm = ccmkit::ccm;

TEST_CASE("Double integrator: constant metric with b + lambda a < 0 and W > 0", "[offline][synthesis]") {
  const std::string solver = GENERATE(std::string("sdp"), std::string("ipopt"));
  INFO("solver " << solver);
  const SystemModel model = system_model_by_name("double_integrator");
  SynthesisSettings s = default_synthesis_settings("double_integrator");
  s.solver = solver;
  s.lambda = 0.8;
  s.verbosity = 0;
  s.certify.quasi_random_points = 2000;
  const SynthesisResult r = synthesize(model, s);
  REQUIRE(r.certified);
  REQUIRE(r.metric.coefficients.size() == 1);  // constant metric
  const Eigen::MatrixXd W = r.metric.coefficients[0];
  const Eigen::MatrixXd P = W.topLeftCorner(2, 2), Q = W.topRightCorner(2, 2);
  // B_perp = [I; 0]: C1 block = Q + Q^T + 2 lambda P.
  const Eigen::MatrixXd C1 = Q + Q.transpose() + 2.0 * s.lambda * P;
  CHECK(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(C1).eigenvalues().maxCoeff() <= -s.eps);
  const Eigen::VectorXd ew = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(W).eigenvalues();
  CHECK(ew.minCoeff() >= s.w_lower * (1.0 - 1e-6));
  // docs/models.md form W = [[a I, b I], [b I, c I]]: the optimum has that symmetry.
  const double a = W(0, 0), b = W(0, 2), c = W(2, 2);
  CHECK(W(1, 1) == Approx(a).epsilon(1e-4));
  CHECK(W(1, 3) == Approx(b).epsilon(1e-4));
  CHECK(std::abs(W(0, 1)) < 1e-4 * a);
  CHECK(b + s.lambda * a < 0.0);
  CHECK(a * c - b * b > 0.0);
  // Minimising the condition number must do at least as well as the published metric at lambda 0.8
  // (a, b, c) = (2.0459, -1.9129, 5.2164), whose condition number is about 5.33.
  Eigen::Matrix2d pub;
  pub << 2.0459, -1.9129, -1.9129, 5.2164;
  const Eigen::Vector2d pe = Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(pub).eigenvalues();
  CHECK(-1.9129 + 0.8 * 2.0459 < 0.0);  // the published metric satisfies the same condition
  CHECK(ew.maxCoeff() / ew.minCoeff() <= pe.maxCoeff() / pe.minCoeff());
  // Closed form: with eps = 0, scale a = 1; the condition binds (b = -lambda), and minimising the
  // condition number of [[1, -lambda], [-lambda, c]] over c gives c = 1 + 2 lambda^2 and
  // kappa* = (sqrt(1 + lambda^2) + lambda)^2 (= 4.329 at lambda = 0.8). The margins eps, w_lower
  // factor make the NLP's optimum slightly worse, never better.
  const double kappa_star = std::pow(std::sqrt(1.0 + s.lambda * s.lambda) + s.lambda, 2);
  const double kappa = r.w_upper / r.w_lower;
  CHECK(kappa >= kappa_star * (1.0 - 1e-9));
  CHECK(kappa <= kappa_star * 1.05);
}

TEST_CASE("Small Manchester-3 synthesis passes verify (ccm conditions) and round-trips the file", "[offline][synthesis]") {
  const std::string solver = GENERATE(std::string("sdp"), std::string("ipopt"));
  INFO("solver " << solver);
  const SystemModel model = system_model_by_name("manchester3");
  SynthesisSettings s = default_synthesis_settings("manchester3");
  s.solver = solver;
  s.lambda = 0.5;
  s.region_lower = Eigen::VectorXd::Constant(3, -1.5);
  s.region_upper = Eigen::VectorXd::Constant(3, 1.5);
  s.initial_grid = 4;
  s.bound_grid = 5;
  s.certify.quasi_random_points = 20000;
  s.verbosity = 0;
  const SynthesisResult r = synthesize(model, s);
  REQUIRE(r.certified);
  CHECK(r.lambda == 0.5);
  ccm::MetricFileData data = to_metric_file_data(r, model);
  CertifySettings cs;  // full 1e5-point check, independent of the synthesis' own check
  const CertificateResult c = certify_file_data(data, cs, "test");
  CHECK(c.passed());
  CHECK(c.points_checked >= 100000);
  const std::string path = (std::filesystem::temp_directory_path() / "ccmkit_test_m3_small.json").string();
  ccm::save_metric_file(data, path);
  const ccm::MetricFileData back = ccm::load_metric_file(path, ccm::SystemSignature{"manchester3", 3, 1});
  CHECK(back.certificate.worst_margin == data.certificate.worst_margin);
  CHECK(verify_metric(back, cs).worst_margin == Approx(c.worst_margin).margin(1e-12));
  std::filesystem::remove(path);
}

TEST_CASE("Committed metrics re-verify with their recorded certificate", "[offline][synthesis]") {
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(CCMKIT_OFFLINE_METRICS_DIR)) {
    if (entry.path().extension() != ".json") continue;
    ++files;
    INFO(entry.path().string());
    const ccm::MetricFileData data = ccm::load_metric_file(entry.path().string());
    CHECK(data.certificate.points_checked >= 100000);
    CHECK(data.certificate.worst_margin >= 0.0);
    CertifySettings cs;
    const CertificateResult c = verify_metric(data, cs);
    CHECK(c.passed());
    CHECK(c.points_checked == data.certificate.points_checked);
    CHECK(c.worst_margin == Approx(data.certificate.worst_margin).margin(1e-9));
  }
  CHECK(files >= 1);
}

TEST_CASE("Synthesis rejects bad settings with a message naming the value", "[offline][synthesis]") {
  const SystemModel model = system_model_by_name("manchester3");
  auto expect_throw = [&](SynthesisSettings s, const std::string& needle) {
    s.verbosity = 0;
    try {
      synthesize(model, s);
      FAIL("no exception for " << needle);
    } catch (const std::invalid_argument& e) {
      CHECK_THAT(e.what(), Catch::Contains(needle));
    }
  };
  SynthesisSettings s = default_synthesis_settings("manchester3");
  SynthesisSettings t = s;
  t.degree = 9;
  expect_throw(t, "degree = 9");
  t = s;
  t.violators_per_round = -5;
  expect_throw(t, "violators_per_round = -5");
  t = s;
  t.killing_samples = -1;
  expect_throw(t, "killing_samples = -1");
  t = s;
  t.local_search_starts = -3;
  expect_throw(t, "local_search_starts = -3");
  t = s;
  t.metric_states = {0, 2};
  t.solver = "ipopt";  // the sdp back end imposes C2 instead
  expect_throw(t, "metric state 2 is actuated");
  t = s;
  t.solver = "mosek";
  expect_throw(t, "solver 'mosek'");
  t = s;
  t.region_lower = Eigen::VectorXd::Zero(2);
  expect_throw(t, "expected nx = 3");
  t = s;
  t.region_upper(1) = t.region_lower(1);
  expect_throw(t, "region dimension 1");
  t = s;
  t.lambda = -1.0;
  expect_throw(t, "lambda = -1");
  CHECK_THROWS_WITH(system_model_by_name("segway"), Catch::Contains("unknown system 'segway'"));
}

TEST_CASE("Infeasible lambda is reported, not thrown", "[offline][synthesis]") {
  const SystemModel model = system_model_by_name("manchester3");
  SynthesisSettings s = default_synthesis_settings("manchester3");
  s.lambda = 50.0;
  s.condition_cap = 20.0;
  s.max_exchange_rounds = 2;
  s.initial_grid = 3;
  s.bound_grid = 3;
  s.certify.quasi_random_points = 2000;
  s.verbosity = 0;
  const SynthesisResult r = synthesize(model, s);
  CHECK_FALSE(r.certified);
  CHECK_FALSE(r.message.empty());
}

TEST_CASE("rho-form synthesis (integral law) passes ccm's rho-form check", "[offline][synthesis]") {
  const SystemModel model = system_model_by_name("manchester3");
  SynthesisSettings s = default_synthesis_settings("manchester3");
  s.lambda = 0.5;
  s.rho_form = true;
  s.rho_degree = 2;
  s.region_lower = Eigen::VectorXd::Constant(3, -1.0);
  s.region_upper = Eigen::VectorXd::Constant(3, 1.0);
  s.initial_grid = 3;
  s.bound_grid = 4;
  s.certify.quasi_random_points = 10000;
  s.verbosity = 0;
  const SynthesisResult r = synthesize(model, s);
  REQUIRE(r.certified);
  REQUIRE(r.metric.has_rho());
  ccm::MetricFileData data = to_metric_file_data(r, model);
  REQUIRE(data.rho.has_value());
  const CertificateResult c = certify_file_data(data, CertifySettings{}, "test");
  INFO("worst " << c.worst_margin << " cond " << c.worst_condition_margin << " lo " << c.worst_lower_margin << " hi "
                << c.worst_upper_margin << " at " << c.worst_point.transpose());
  CHECK(c.passed());
  // Removing rho must break the rho-form condition (C - rho B B^T <= 0 needs rho > 0 somewhere).
  for (auto& v : data.rho->coefficients) v = 0.0;
  CHECK_FALSE(verify_metric(data, CertifySettings{}).passed());
}

// Independent 1-D computation of the smallest condition number of W = [[a I, b I], [b I, c I]]
// (a 2x2 eigenvalue ratio) subject to W >= w_l I and 2 (b + lambda a) <= -e (C1 with margin e):
// for each a on a fine grid the best b is the binding one (b = -lambda a - e/2) and the best c is
// found by golden-section search of the ratio (unimodal in c). No SDP, no closed form.
static double di_min_condition(double lambda, double e, double w_l) {
  auto cond = [&](double a, double c) {
    const double b = -lambda * a - 0.5 * e;
    const double tr = a + c, det = a * c - b * b;
    if (det <= 0.0) return 1e300;
    const double disc = std::sqrt(std::max(0.0, 0.25 * tr * tr - det));
    const double lmin = 0.5 * tr - disc, lmax = 0.5 * tr + disc;
    if (lmin < w_l) return 1e300;  // scaled below: W >= w_l I is imposed by a scan over a
    return lmax / w_l;
  };
  double best = 1e300;
  for (int ia = 0; ia <= 4000; ++ia) {
    const double a = w_l * (1.0 + 4.0 * ia / 4000.0);
    double lo = a, hi = 200.0 * a;  // c >= a is necessary for lambda > 0 (b^2 < a c)
    for (int it = 0; it < 200; ++it) {
      const double m1 = lo + 0.381966 * (hi - lo), m2 = hi - 0.381966 * (hi - lo);
      // cond is +inf where lmin < w_l; minimise max-eigenvalue among feasible c: treat inf as large.
      if (cond(a, m1) <= cond(a, m2)) hi = m2; else lo = m1;
    }
    best = std::min(best, cond(a, 0.5 * (lo + hi)));
  }
  return best;
}

TEST_CASE("LMI path reproduces the double integrator's optimum (closed form and an independent 1-D search)",
          "[offline][synthesis][sdp]") {
  const SystemModel model = system_model_by_name("double_integrator");
  for (double lambda : {0.8, 1.5, 3.5}) {
    INFO("lambda " << lambda);
    SynthesisSettings s = default_synthesis_settings("double_integrator");
    s.solver = "sdp";
    s.lambda = lambda;
    s.eps = 1e-6;
    s.nlp_eps_factor = 2.0;          // C1 <= -2e-6 I at the samples
    s.nlp_w_lower_factor = 1.0 + 1e-6;
    s.verbosity = 0;
    s.certify.quasi_random_points = 2000;
    const SynthesisResult r = synthesize(model, s);
    REQUIRE(r.certified);
    const double kappa = r.w_upper / r.w_lower;
    const double kappa_star = std::pow(std::sqrt(1.0 + lambda * lambda) + lambda, 2);  // eps = 0
    const double kappa_1d = di_min_condition(lambda, 2e-6, 1.0 + 1e-6);
    CHECK(kappa_1d == Approx(kappa_star).epsilon(1e-4));
    // The SDP reaches the optimum to the interior point's tolerance (Ipopt with its slack bound: 4 %).
    CHECK(kappa >= kappa_star * (1.0 - 1e-6));
    CHECK(kappa == Approx(kappa_1d).epsilon(5e-4));  // bounds rounded outwards by 1e-4 each
  }
}

TEST_CASE("Killing condition: imposed where W depends on actuated states, and a violating metric is refused",
          "[offline][synthesis][killing]") {
  const SystemModel model = system_model_by_name("double_integrator");
  // x = (p1, p2, v1, v2), B = [0; I]: v1, v2 are actuated. C2 says B_perp^T (d_b W) B_perp = 0, i.e.
  // the position block of W must not depend on v; the other blocks may (the structure allows it).
  SynthesisSettings s = default_synthesis_settings("double_integrator");
  s.solver = "sdp";
  s.metric_states = {2};  // v1: actuated
  s.degree = 2;
  s.lambda = 0.8;
  s.region_lower = Eigen::VectorXd::Constant(4, -2.0);
  s.region_upper = Eigen::VectorXd::Constant(4, 2.0);
  s.verbosity = 0;
  s.certify.quasi_random_points = 5000;
  const SynthesisResult r = synthesize(model, s);
  REQUIRE(r.certified);
  CHECK(r.certificate.worst_killing_violation >= 0.0);
  CHECK(r.certificate.worst_killing_violation <= 1e-7 * r.w_upper);
  // The file path (ccm's killing_violation inside verify_metric) checks C2 as well.
  ccm::MetricFileData data = to_metric_file_data(r, model);
  CertifySettings fcs;
  fcs.quasi_random_points = 5000;
  const CertificateResult fc = certify_file_data(data, fcs, "test");
  CHECK(fc.passed());
  CHECK(fc.worst_killing_violation <= 1e-7 * data.w_upper);
  ccm::MetricFileData broken = data;
  broken.coefficients[2](0, 0) += 0.002;  // the position block now depends on v1 (monomial v1^2)
  const CertificateResult bc = verify_metric(broken, fcs);
  CHECK_FALSE(bc.passed());
  CHECK(bc.worst_killing_violation > 1e-4);
  // The position block (rows/cols 0, 1) of every non-constant coefficient vanishes.
  for (std::size_t i = 1; i < r.metric.coefficients.size(); ++i)
    CHECK(r.metric.coefficients[i].topLeftCorner(2, 2).cwiseAbs().maxCoeff() < 1e-8);

  // A metric whose velocity block depends on v1 passes C2; one whose position block does is refused.
  DualMetric ok;
  ok.basis = MonomialBasis(4, {2}, 2, {2.0});
  Eigen::MatrixXd W0 = Eigen::MatrixXd::Zero(4, 4);
  W0 << 1.674, 0, -1.359, 0, 0, 1.674, 0, -1.359, -1.359, 0, 3.855, 0, 0, -1.359, 0, 3.855;
  ok.coefficients.assign(static_cast<std::size_t>(ok.basis.size()), Eigen::MatrixXd::Zero(4, 4));
  ok.coefficients[0] = W0;
  ok.coefficients[2](2, 2) = 0.05;  // + 0.05 (v1/2)^2 in the (v1, v1) entry
  DualMetric bad = ok;
  // + 0.002 (v1/2)^2 in the (p1, p1) entry: d_{b_1} W_11 = 0.002 v1 / 2; small enough that C1
  // (whose position block sees W_11 through 2 lambda W) still holds with margin.
  bad.coefficients[2](0, 0) = 0.002;
  CertifySettings cs;
  cs.quasi_random_points = 5000;
  const Eigen::VectorXd lo = s.region_lower, hi = s.region_upper;
  const CertificateResult cok = certify_region(make_point_evaluator(model, ok, 0.8, false), lo, hi, 0.01, 1.0, 20.0, cs);
  const CertificateResult cbad = certify_region(make_point_evaluator(model, bad, 0.8, false), lo, hi, 0.01, 1.0, 20.0, cs);
  CHECK(cok.passed());
  CHECK(cok.worst_killing_violation < 1e-12);
  CHECK_FALSE(cbad.passed());
  // Largest |d_{b_1} W_11| on |v1| <= 2: 0.002 * 2 v1 / 4 = 0.002 at the box edge.
  CHECK(cbad.worst_killing_violation == Approx(0.002).epsilon(1e-6));
  CHECK(cbad.worst_condition_margin > 0.0);  // C1 itself holds: the refusal is C2's
}

TEST_CASE("quadrotor10: A matches central differences of f, B_perp annihilates B", "[offline][synthesis]") {
  const SystemModel m = system_model_by_name("quadrotor10");
  REQUIRE(m.nx == 10);
  REQUIRE(m.nu == 4);
  CHECK((m.B_perp.transpose() * m.B).cwiseAbs().maxCoeff() == 0.0);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int t = 0; t < 20; ++t) {
    Eigen::VectorXd x(10);
    for (int i = 0; i < 10; ++i) x(i) = m.lower(i) + (m.upper(i) - m.lower(i)) * u(rng);
    const Eigen::MatrixXd A = m.A(x);
    for (int j = 0; j < 10; ++j) {
      Eigen::VectorXd xp = x, xm = x;
      xp(j) += 1e-6;
      xm(j) -= 1e-6;
      CHECK(((m.f(xp) - m.f(xm)) / 2e-6 - A.col(j)).cwiseAbs().maxCoeff() < 1e-6);
    }
  }
  // Hover is an equilibrium: tau = g, level attitude.
  Eigen::VectorXd hover = Eigen::VectorXd::Zero(10);
  hover(6) = 9.81;
  CHECK(m.f(hover).cwiseAbs().maxCoeff() < 1e-12);
}

// The 1-D double integrator z1' = z2, z2' = u in the coordinates x = (z1 + z2^2 / 2, z2):
// x1' = x2 + x2 u, x2' = u, so B(x) = (x2, 1) depends on the state. Killing's condition is
// coordinate-free: W(x) = D W0 D^T with D = dx/dz = [[1, x2], [0, 1]] and a constant CCM W0 of the
// z system satisfies C2 exactly, while the constant W0 itself does not (in x coordinates).
static SystemModel sheared_double_integrator() {
  SystemModel m;
  m.name = "sheared_double_integrator";
  m.nx = 2;
  m.nu = 1;
  m.f = [](const Eigen::VectorXd& x) { return Eigen::Vector2d(x(1), 0.0).eval(); };
  m.A = [](const Eigen::VectorXd&) { return (Eigen::Matrix2d() << 0, 1, 0, 0).finished().eval(); };
  m.B_of_x = [](const Eigen::VectorXd& x) { return Eigen::MatrixXd(Eigen::Vector2d(x(1), 1.0)); };
  m.B = Eigen::Vector2d(0.0, 1.0);
  m.lower = Eigen::Vector2d(-2.0, -1.0);
  m.upper = Eigen::Vector2d(2.0, 1.0);
  return m;
}

TEST_CASE("State-dependent B: C2 holds for the transported metric, fails for a constant one, and is imposed by synthesis",
          "[offline][synthesis][killing]") {
  const SystemModel m = sheared_double_integrator();
  const double a = 1.674, b = -1.359, c = 3.855;  // b + 0.8 a < 0: a CCM of the z system at lambda 0.8
  // W(x) = D W0 D^T = [[a + 2 b x2 + c x2^2, b + c x2], [b + c x2, c]] in the basis (1, x2, x2^2).
  DualMetric transported;
  transported.basis = MonomialBasis(2, {1}, 2, {1.0});
  transported.coefficients = {(Eigen::Matrix2d() << a, b, b, c).finished(), (Eigen::Matrix2d() << 2 * b, c, c, 0).finished(),
                              (Eigen::Matrix2d() << c, 0, 0, 0).finished()};
  DualMetric constant;
  constant.basis = MonomialBasis(2, {}, 0);
  constant.coefficients = {(Eigen::Matrix2d() << a, b, b, c).finished()};
  CertifySettings cs;
  cs.quasi_random_points = 3000;
  const CertificateResult ct = certify_region(make_point_evaluator(m, transported, 0.8, false), m.lower, m.upper, 0.0, 0.0,
                                              1e6, cs);
  const CertificateResult cc = certify_region(make_point_evaluator(m, constant, 0.8, false), m.lower, m.upper, 0.0, 0.0,
                                              1e6, cs);
  CHECK(ct.worst_killing_violation < 1e-7);  // central differences of B(x): exact for B affine in x
  CHECK(ct.worst_condition_margin >= 0.0);   // C1 transported too
  CHECK(cc.worst_killing_violation > 0.1);
  CHECK_FALSE(cc.passed());

  SynthesisSettings s;
  s.solver = "sdp";
  s.metric_states = {1};
  s.degree = 2;
  s.lambda = 0.8;
  s.region_lower = m.lower;
  s.region_upper = m.upper;
  s.condition_cap = 1000.0;
  s.verbosity = 0;
  s.certify.quasi_random_points = 3000;
  const SynthesisResult r = synthesize(m, s);
  REQUIRE(r.certified);
  CHECK(r.certificate.worst_killing_violation <= 1e-7 * r.w_upper);
  CHECK_THROWS_WITH([&] {
    SynthesisSettings t = s;
    t.solver = "ipopt";
    t.metric_states = {};
    t.degree = 0;
    synthesize(m, t);
  }(), Catch::Contains("state-dependent B"));
}

TEST_CASE("Bisection reports every newly certified metric; a time limit keeps the best so far", "[offline][synthesis][sdp]") {
  const SystemModel model = system_model_by_name("double_integrator");
  SynthesisSettings s = default_synthesis_settings("double_integrator");
  s.lambda_min = 0.5;
  s.lambda_max = 2.0;
  s.bisection_steps = 3;
  s.verbosity = 0;
  s.certify.quasi_random_points = 2000;
  std::vector<double> reported;
  s.on_certified = [&](const SynthesisResult& r) {
    CHECK(r.certified);
    reported.push_back(r.lambda);
  };
  const SynthesisResult r = synthesize(model, s);
  REQUIRE(r.certified);
  REQUIRE(reported.size() >= 2);
  CHECK(std::is_sorted(reported.begin(), reported.end()));
  CHECK(reported.back() == r.lambda);
  // Condition cap 1000 admits every lambda in [0.5, 2]: bisection climbs to 2 - 1.5 / 8.
  CHECK(r.lambda == Approx(1.8125));

  SynthesisSettings t = s;
  t.time_limit_s = 1e-9;  // no solve may start
  reported.clear();
  const SynthesisResult none = synthesize(model, t);
  CHECK_FALSE(none.certified);
  CHECK_THAT(none.message, Catch::Contains("time limit"));
  CHECK(reported.empty());
}

TEST_CASE("Reflection symmetry: same optimum with half the LMI problem, W(Sx) = S W(x) S, a wrong symmetry refused",
          "[offline][synthesis][sdp]") {
  // Double integrator x = (p1, p2, v1, v2): S = diag(-1, 1, -1, 1) (mirror p1 -> -p1) maps f to S f
  // and range B = span(e_v1, e_v2) onto itself. W polynomial in v1 (actuated: C2 imposed as well).
  const SystemModel model = system_model_by_name("double_integrator");
  SynthesisSettings s = default_synthesis_settings("double_integrator");
  s.solver = "sdp";
  s.metric_states = {2};
  s.degree = 2;
  s.lambda = 0.8;
  s.region_lower = Eigen::VectorXd::Constant(4, -2.0);
  s.region_upper = Eigen::VectorXd::Constant(4, 2.0);
  s.verbosity = 0;
  s.certify.quasi_random_points = 5000;
  const SynthesisResult full = synthesize(model, s);
  SynthesisSettings t = s;
  t.symmetry = {-1, 1, -1, 1};
  std::vector<std::string> lines;
  t.verbosity = 1;
  t.progress = [&](const std::string& l) { lines.push_back(l); };
  const SynthesisResult sym = synthesize(model, t);
  REQUIRE(full.certified);
  REQUIRE(sym.certified);
  // The sampled problem is S-invariant, so restricting W loses nothing: same condition number
  // (to the interior point's tolerance and the 1e-4 outward rounding of both bounds).
  CHECK(sym.w_upper / sym.w_lower == Approx(full.w_upper / full.w_lower).epsilon(1e-3));
  CHECK(sym.bound_samples < full.bound_samples);
  bool reported = false;
  for (const auto& l : lines)
    if (l.find("coefficients fixed at 0") != std::string::npos) reported = true;
  CHECK(reported);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  const Eigen::Vector4d sv(-1, 1, -1, 1);
  for (int k = 0; k < 10; ++k) {
    const Eigen::Vector4d x(u(rng), u(rng), u(rng), u(rng));
    const Eigen::MatrixXd lhs = sym.metric.W(sv.asDiagonal() * x);
    const Eigen::MatrixXd rhs = sv.asDiagonal() * sym.metric.W(x) * sv.asDiagonal();
    CHECK((lhs - rhs).cwiseAbs().maxCoeff() <= 1e-12 * (1.0 + lhs.cwiseAbs().maxCoeff()));
  }
  // Manchester-3 is not mirror symmetric in (x1, x3): refused with a message naming the system.
  SynthesisSettings m3 = default_synthesis_settings("manchester3");
  m3.symmetry = {-1, 1, -1};
  m3.verbosity = 0;
  CHECK_THROWS_WITH(synthesize(system_model_by_name("manchester3"), m3), Catch::Contains("not a symmetry of system 'manchester3'"));
  m3.symmetry = {-1, 1};
  CHECK_THROWS_WITH(synthesize(system_model_by_name("manchester3"), m3), Catch::Contains("expected nx = 3"));
  // The PVTOL preset's mirror symmetry holds for the model: it is checked before any solve, so a run
  // stopped by its time limit before the first solve gets past the check without throwing.
  SynthesisSettings pv = default_synthesis_settings("pvtol");
  REQUIRE(pv.symmetry.size() == 6);
  pv.lambda = 0.83;
  pv.verbosity = 0;
  pv.time_limit_s = 1e-9;
  SynthesisResult pr;
  CHECK_NOTHROW(pr = synthesize(system_model_by_name("pvtol"), pv));
  CHECK_THAT(pr.message, Catch::Contains("time limit"));
  pv.symmetry = {1, 1, -1, 1, 1, 1};  // phi alone is not a symmetry (f_vx = vz phidot - g sin phi)
  CHECK_THROWS_WITH(synthesize(system_model_by_name("pvtol"), pv), Catch::Contains("not a symmetry"));
}

TEST_CASE("cart_pendulum (state-dependent B): C2 imposed and certified, degree 0 reproduces the closed-form optimum",
          "[offline][synthesis][killing]") {
  const SystemModel model = system_model_by_name("cart_pendulum");
  REQUIRE_FALSE(model.constant_input());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int t = 0; t < 20; ++t) {
    const Eigen::Vector2d x(model.lower(0) + (model.upper(0) - model.lower(0)) * u(rng),
                            model.lower(1) + (model.upper(1) - model.lower(1)) * u(rng));
    CHECK(model.input_matrix(x)(1) == Approx(-std::cos(x(0)) / 0.5));
    CHECK((model.annihilator(x).transpose() * model.input_matrix(x)).cwiseAbs().maxCoeff() < 1e-14);
    // d b / dx by central differences in the model: only d b_2 / d theta = sin(theta) / l.
    const Eigen::MatrixXd D = model.input_column_jacobians(x)[0];
    CHECK(D(1, 0) == Approx(std::sin(x(0)) / 0.5).margin(1e-8));
    CHECK(std::abs(D(0, 0)) + std::abs(D(0, 1)) + std::abs(D(1, 1)) < 1e-12);
  }
  // B_perp = (1, 0): for a constant W, B_perp^T C B_perp = 2 W_12 + 2 lambda W_11 does not see the
  // pendulum's nonlinearity, so the optimal constant metric is the 1-D double integrator's:
  // kappa* = (sqrt(1 + lambda^2) + lambda)^2 for vanishing margins (independent 1-D search above).
  for (double lambda : {0.8, 1.5}) {
    INFO("lambda " << lambda);
    SynthesisSettings s = default_synthesis_settings("cart_pendulum");
    s.metric_states = {};
    s.degree = 0;
    s.symmetry.clear();
    s.lambda = lambda;
    s.eps = 1e-6;
    s.nlp_eps_factor = 2.0;
    s.nlp_w_lower_factor = 1.0 + 1e-6;
    s.verbosity = 0;
    s.certify.quasi_random_points = 2000;
    const SynthesisResult r = synthesize(model, s);
    REQUIRE(r.certified);
    CHECK(r.w_upper / r.w_lower == Approx(di_min_condition(lambda, 2e-6, 1.0 + 1e-6)).epsilon(5e-4));
  }
  // The preset: W quadratic in (theta, omega); omega is actuated, so C2 keeps W_11 free of omega.
  SynthesisSettings s = default_synthesis_settings("cart_pendulum");
  s.lambda = 1.5;
  s.verbosity = 0;
  s.certify.quasi_random_points = 5000;
  const SynthesisResult r = synthesize(model, s);
  REQUIRE(r.certified);
  CHECK(r.certificate.worst_killing_violation <= 1e-7 * r.w_upper);
  // Certified by the file path too (ccm's conditions with B_perp(x) and killing_violation with
  // d b / dx from the model's dBu_dx); a W_11 that depends on omega is refused by C2 alone.
  ccm::MetricFileData data = to_metric_file_data(r, model);
  CertifySettings fcs;
  fcs.quasi_random_points = 5000;
  const CertificateResult fc = certify_file_data(data, fcs, "test");
  CHECK(fc.passed());
  ccm::MetricFileData broken = data;
  const auto& ex = broken.exponents;
  std::size_t omega2 = ex.size();
  for (std::size_t i = 0; i < ex.size(); ++i)
    if (ex[i] == std::vector<int>{0, 2}) omega2 = i;  // monomial omega^2 (depends_on = {theta, omega})
  REQUIRE(omega2 < ex.size());
  broken.coefficients[omega2](0, 0) += 1e-4;  // d_b W_11 = -cos(theta)/l * 2e-4 omega != 0 (up to 1.2e-3)
  const CertificateResult bc = verify_metric(broken, fcs);
  CHECK_FALSE(bc.passed());
  CHECK(bc.worst_killing_violation > 1e-3);
  CHECK(bc.worst_condition_margin > 0.0);  // C1 still holds (it moves by <= 2e-4 omega g / l): the refusal is C2's
}
