// CCM feedback laws: closed forms, first-variation check by finite differences, saturation,
// region and NaN handling, float.

#include <catch2/catch.hpp>
#include <random>

#include "ccmkit/ccm/ccm_conditions.hpp"
#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "metric_fixtures.hpp"
#include "test_utils.hpp"

using namespace ccmkit;

using DIFeedback = ccm::CcmFeedback<DoubleIntegrator<double>, 1>;
using M3Feedback = ccm::CcmFeedback<Manchester3<double>, 8>;
static_assert(TrackingFeedback<DIFeedback, DoubleIntegrator<double>>);
static_assert(TrackingFeedback<ccm::CcmFeedback<Manchester3<float>, 8>, Manchester3<float>>);

namespace {
ccm::PolynomialDualMetric<double, 4, 1> di_metric(double rho) {
  auto m = ccm::published_double_integrator_metric(0.8);
  m.has_rho = true;
  m.rho_basis.n_terms = 1;
  m.rho_basis.n_dep = 0;
  m.rho_coefficient[0] = rho;
  return m;
}
const Eigen::Vector3d kLo = Eigen::Vector3d::Constant(-2.0);
const Eigen::Vector3d kHi = Eigen::Vector3d::Constant(2.0);
}  // namespace

TEST_CASE("min-norm law on a constant metric: closed form and zero at x = x_nom", "[ccm][feedback]") {
  const DoubleIntegrator<double> sys;
  const auto metric = di_metric(20.0);
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  const DIFeedback fb(sys, metric, {}, fs);
  const Eigen::Matrix4d M = metric.coefficient[0].inverse();
  std::mt19937_64 rng(31);
  const Eigen::Vector4d lo = Eigen::Vector4d::Constant(-2), hi = Eigen::Vector4d::Constant(2);
  for (int trial = 0; trial < 50; ++trial) {
    const Eigen::Vector4d x = test::uniform_in_box(rng, lo, hi), xn = test::uniform_in_box(rng, lo, hi);
    const Eigen::Vector2d un = test::uniform_in_box(rng, Eigen::Vector2d(-1, -1), Eigen::Vector2d(1, 1));
    const auto r = fb.compute(x, xn, un);
    REQUIRE(r.valid);
    const Eigen::Vector4d dx = x - xn;
    const double E = dx.dot(M * dx);
    REQUIRE(r.energy == Approx(E).epsilon(1e-13));
    const Eigen::Matrix<double, 4, 2> B = sys.B(x);
    const double a = 2 * dx.dot(M * (sys.f(x) + B * un)) - 2 * dx.dot(M * (sys.f(xn) + B * un)) + 2 * 0.8 * E;
    const Eigen::Vector2d b = 2 * B.transpose() * M * dx;
    const Eigen::Vector2d k = a <= 0 ? Eigen::Vector2d::Zero() : Eigen::Vector2d(-(a / b.squaredNorm()) * b);
    REQUIRE((r.k - k).norm() <= 1e-10 * (1 + k.norm()));
    REQUIRE(r.energy_rate <= 1e-10 * (1 + std::abs(a)));
    REQUIRE((fb(0, x, xn, un) - r.k).norm() == 0.0);  // TrackingFeedback call = host API
    REQUIRE(fb.compute(xn, xn, un).k.norm() == 0.0);
  }
}

TEST_CASE("integral law on a constant metric: k = -1/2 rho B^T M dx", "[ccm][feedback]") {
  const DoubleIntegrator<double> sys;
  const auto metric = di_metric(20.0);
  ccm::CcmFeedbackSettings fs;
  fs.law = ccm::CcmLaw::Integral;
  fs.saturate = false;
  const DIFeedback fb(sys, metric, {}, fs);
  const Eigen::Matrix4d M = metric.coefficient[0].inverse();
  const Eigen::Vector4d x(0.3, -0.2, 1.0, 0.5), xn(-0.1, 0.4, 0.0, 0.2);
  const auto r = fb.compute(x, xn, Eigen::Vector2d::Zero());
  const Eigen::Vector2d k = -0.5 * 20.0 * sys.B(x).transpose() * M * (x - xn);
  REQUIRE((r.k - k).norm() < 1e-12);
  // The integral law needs rho.
  auto no_rho = metric;
  no_rho.has_rho = false;
  REQUIRE_THROWS_WITH(DIFeedback(sys, no_rho, {}, fs), Catch::Matchers::Contains("rho"));
}

TEST_CASE("min-norm law achieves dE/dt <= -2 lambda E (first variation vs finite differences)", "[ccm][feedback]") {
  // Polynomial metric on Manchester-3 (not certified: the check is the identity
  // dE/dt = a + b^T k for the law's own a, b, which holds for any metric at a true geodesic).
  const Manchester3<double> sys;
  const auto metric = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  ccm::GeodesicSettings gs;
  gs.degree = 6;
  gs.nodes = 13;
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  const ccm::CcmFeedback<Manchester3<double>, 8, 6, 13> fb(sys, metric, gs, fs);
  std::mt19937_64 rng(32);
  int active = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d xn = 0.5 * test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Vector3d x = xn + 0.3 * test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Matrix<double, 1, 1> un(0.3);
    const auto r = fb.compute(x, xn, un);
    REQUIRE(r.valid);
    REQUIRE(r.geodesic_converged);
    const double h = 1e-6;
    const Eigen::Vector3d xp = x + h * (sys.f(x) + sys.B(x) * (un + r.k));
    const Eigen::Vector3d xnp = xn + h * (sys.f(xn) + sys.B(xn) * un);
    const Eigen::Vector3d xm = x - h * (sys.f(x) + sys.B(x) * (un + r.k));
    const Eigen::Vector3d xnm = xn - h * (sys.f(xn) + sys.B(xn) * un);
    const double Edot = (fb.compute(xp, xnp, un).energy - fb.compute(xm, xnm, un).energy) / (2 * h);
    const double lam = fb.lambda();
    INFO("Edot " << Edot << " -2 lambda E " << -2 * lam * r.energy << " rate " << r.energy_rate);
    // rate = dE/dt + 2 lambda E predicted by the law
    REQUIRE(Edot + 2 * lam * r.energy == Approx(r.energy_rate).margin(1e-5 * (1 + r.energy)));
    if (r.k.norm() > 0) {
      ++active;
      REQUIRE(Edot <= -2 * lam * r.energy + 1e-5 * (1 + r.energy));
    }
  }
  REQUIRE(active > 5);
}

TEST_CASE("saturation, region flag and bad input", "[ccm][feedback]") {
  Manchester3<double> sys;
  sys.control_limit = 0.05;
  const auto metric = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const M3Feedback fb(sys, metric);
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  const M3Feedback fb_free(sys, metric, {}, fs);
  const Eigen::Vector3d xn(0.1, 0.2, -0.1), x(0.8, -0.6, 0.9);
  const Eigen::Matrix<double, 1, 1> un(0.02);
  const auto free = fb_free.compute(x, xn, un);
  REQUIRE(std::abs(free.k(0)) > 0.1);
  REQUIRE_FALSE(free.saturated);
  const auto sat = fb.compute(x, xn, un);
  REQUIRE(sat.saturated);
  REQUIRE(sat.k_unsaturated(0) == Approx(free.k(0)));
  REQUIRE(std::abs(un(0) + sat.k(0)) == Approx(0.05));
  REQUIRE(std::signbit(sat.k(0)) == std::signbit(free.k(0)));
  REQUIRE_FALSE(sat.out_of_region);
  const auto out = fb.compute(Eigen::Vector3d(2.5, 0.0, 0.0), xn, un);
  REQUIRE(out.out_of_region);
  REQUIRE(out.valid);
  const Eigen::Vector3d nan_x(0.0, std::nan(""), 0.0);
  REQUIRE_THROWS_WITH(fb.compute(nan_x, xn, un), Catch::Matchers::Contains("x[1]"));
  REQUIRE_THROWS_WITH(fb.compute(x, nan_x, un), Catch::Matchers::Contains("x_nom[1]"));
  REQUIRE_THROWS_AS(fb.compute(x, xn, Eigen::Matrix<double, 1, 1>(INFINITY)), std::invalid_argument);
  // The device-side call never returns NaN.
  REQUIRE(fb(0, nan_x, xn, un).allFinite());
  REQUIRE(fb(0, nan_x, xn, un).norm() == 0.0);
}

TEST_CASE("float feedback agrees with double", "[ccm][feedback][float]") {
  const Manchester3<double> sysd;
  const Manchester3<float> sysf;
  const auto md = ccm::to_polynomial_metric<double, 3, 8>(test::quadratic_metric_data());
  const auto mf = ccm::to_polynomial_metric<float, 3, 8>(test::quadratic_metric_data());
  ccm::GeodesicSettings gf;
  gf.tolerance = 1e-6;
  const M3Feedback fbd(sysd, md);
  const ccm::CcmFeedback<Manchester3<float>, 8> fbf(sysf, mf, gf);
  std::mt19937_64 rng(33);
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::Vector3d xn = 0.5 * test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Vector3d x = xn + 0.3 * test::uniform_in_box(rng, kLo, kHi);
    const Eigen::Matrix<double, 1, 1> un(0.1);
    const auto rd = fbd.compute(x, xn, un);
    const auto rf = fbf.compute(x.cast<float>(), xn.cast<float>(), un.cast<float>());
    REQUIRE(rf.valid);
    REQUIRE(double(rf.energy) == Approx(rd.energy).epsilon(1e-4));
    REQUIRE(double(rf.k(0)) == Approx(rd.k(0)).epsilon(1e-3).margin(1e-3 * (1 + std::abs(rd.k(0)))));
  }
}
