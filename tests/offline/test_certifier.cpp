// Dense certifier: finds planted violations, agrees with ccm's conditions, Halton points.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <random>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/certifier.hpp"
#include "ccmkit/offline/metric_io.hpp"
#include "ccmkit/offline/synthesis.hpp"

using namespace ccmkit::offline;
namespace ccm = ccmkit::ccm;

namespace {
const std::string kM3 = std::string(CCMKIT_OFFLINE_METRICS_DIR) + "/manchester3.json";
}

TEST_CASE("Halton points are in the unit cube and well spread", "[offline][certify]") {
  const int n = 3;
  const long N = 4096;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(n);
  for (long i = 1; i <= N; ++i) {
    const Eigen::VectorXd p = halton_point(i, n);
    CHECK(p.minCoeff() >= 0.0);
    CHECK(p.maxCoeff() < 1.0);
    mean += p / static_cast<double>(N);
  }
  CHECK((mean.array() - 0.5).abs().maxCoeff() < 0.01);
  CHECK(halton_point(1, 1)(0) == Approx(0.5));
  CHECK(halton_point(2, 2)(1) == Approx(2.0 / 3.0));
  CHECK_THROWS_AS(halton_point(0, 2), std::invalid_argument);
}

TEST_CASE("Dense set: grid, Halton and all vertices", "[offline][certify]") {
  CertifySettings s;
  s.quasi_random_points = 1000;
  s.grid_budget = 64;  // 4^3
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(3, -1.0), hi = Eigen::VectorXd::Constant(3, 2.0);
  const auto pts = dense_points(lo, hi, s);
  CHECK(pts.size() == 64 + 1000 + 8);
  int vertices = 0;
  for (const auto& p : pts) {
    CHECK((p - lo).minCoeff() >= 0.0);
    CHECK((hi - p).minCoeff() >= 0.0);
    if (((p - lo).cwiseAbs().array() < 1e-15 || (p - hi).cwiseAbs().array() < 1e-15).all()) ++vertices;
  }
  CHECK(vertices >= 8);
  CHECK_THROWS_AS(dense_points(hi, lo, s), std::invalid_argument);
}

TEST_CASE("Certifier finds a violation planted in a small neighbourhood of a known point", "[offline][certify]") {
  const ccm::MetricFileData data = ccm::load_metric_file(kM3);
  // Evaluator of the committed metric (via the offline module's own C1) plus a planted bump:
  // the condition fails only within a box of half-width 5% of the region around a known x*.
  DualMetric metric;  // the committed metric in raw coordinates (basis scale 1)
  metric.basis = MonomialBasis(3, data.depends_on, 2);
  REQUIRE(metric.basis.exponents() == data.exponents);
  metric.coefficients = data.coefficients;
  const SystemModel model = system_model_by_name("manchester3");
  const PointEvaluator good = make_point_evaluator(model, metric, data.lambda, false);
  const Eigen::VectorXd width = data.region_upper - data.region_lower;
  const Eigen::VectorXd xs = data.region_lower + width.cwiseProduct(Eigen::Vector3d(0.63, 0.27, 0.55));
  const Eigen::VectorXd half = 0.05 * width;
  PointEvaluator planted = [&](const Eigen::VectorXd& x) {
    PointConditions c = good(x);
    const double r = (x - xs).cwiseQuotient(half).cwiseAbs().maxCoeff();
    if (r <= 1.0) c.condition_max_eig = std::max(c.condition_max_eig, 1.0 - 0.5 * r);  // >= 0.5: violated
    return c;
  };
  CertifySettings s;
  const CertificateResult ok = certify_region(good, data.region_lower, data.region_upper, data.eps, data.w_lower,
                                              data.w_upper, s);
  CHECK(ok.passed());
  CHECK(ok.points_checked >= 100000);
  const CertificateResult bad = certify_region(planted, data.region_lower, data.region_upper, data.eps, data.w_lower,
                                               data.w_upper, s);
  INFO("xs " << xs.transpose() << " worst " << bad.worst_point.transpose() << " region " << data.region_lower.transpose());
  CHECK_FALSE(bad.passed());
  CHECK((bad.worst_point - xs).cwiseQuotient(half).cwiseAbs().maxCoeff() <= 1.0);
  CHECK(bad.worst_condition.front().margin < -0.5);
  CHECK(bad.worst_lower_margin >= 0.0);  // only C1 was planted
}

TEST_CASE("verify_metric (ccm conditions) catches a metric perturbed to violate W >= w_lower at known points",
          "[offline][certify]") {
  ccm::MetricFileData data = ccm::load_metric_file(kM3);
  CertifySettings s;
  s.quasi_random_points = 20000;
  REQUIRE(verify_metric(data, s).passed());
  // Add the monomial -0.9 (x1 / x1max)^8 I: negligible inside, it lowers W by 0.9 on the faces
  // |x1| = x1max, so lambda_min(W) < w_lower there while W stays positive definite (W >= 1.0 I before).
  const double x1max = data.region_upper(0);
  data.exponents.push_back({8, 0});
  data.coefficients.push_back(-0.9 / std::pow(x1max, 8) * Eigen::Matrix3d::Identity());
  const CertificateResult c = verify_metric(data, s);
  CHECK_FALSE(c.passed());
  CHECK(c.worst_lower_margin < -0.5);
  CHECK(std::abs(c.worst_bounds.front().x(0)) > 0.9 * x1max);
}

TEST_CASE("Offline C1 evaluation agrees with ccm's check_ccm_at on random points", "[offline][certify]") {
  const ccm::MetricFileData data = ccm::load_metric_file(kM3);
  DualMetric metric;
  metric.basis = MonomialBasis(3, data.depends_on, 2);
  metric.coefficients = data.coefficients;
  const PointEvaluator ours = make_point_evaluator(system_model_by_name("manchester3"), metric, data.lambda, false);
  // verify_metric on a single-point "box" is awkward; compare through the certifier on a tiny box instead.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int t = 0; t < 20; ++t) {
    Eigen::VectorXd c(3);
    for (int i = 0; i < 3; ++i) c(i) = 1.9 * U(rng);
    ccm::MetricFileData d = data;
    d.region_lower = c.array() - 1e-9;
    d.region_upper = c.array() + 1e-9;
    CertifySettings s;
    s.quasi_random_points = 1;
    s.grid_budget = 1;
    s.vertices = false;
    s.threads = 1;
    const CertificateResult theirs = verify_metric(d, s);
    const PointConditions mine = ours(theirs.worst_point);
    CHECK(theirs.worst_condition_margin == Approx(-d.eps - mine.condition_max_eig).margin(1e-9));
    CHECK(theirs.w_min == Approx(mine.w_min_eig).margin(1e-9));
  }
}

TEST_CASE("Local search finds a violation between the dense points, and where", "[offline][certify]") {
  // margin(x) = (x0 - 0.5037)^2 + (x1 + 0.2113)^2 - 1e-4: negative only in a disc of radius 0.01
  // around a point that is none of the 6 x 6 grid, 40 Halton points or vertices of [-1, 1]^2.
  const Eigen::Vector2d c(0.5037, -0.2113);
  PointEvaluator ev = [c](const Eigen::VectorXd& x) {
    PointConditions pc;
    pc.condition_max_eig = -((x - c).squaredNorm() - 1e-4);  // eps = 0: margin = -condition_max_eig
    pc.w_min_eig = 2.0;
    pc.w_max_eig = 2.0;
    return pc;
  };
  CertifySettings s;
  s.quasi_random_points = 40;
  s.grid_budget = 36;
  s.threads = 1;
  const Eigen::VectorXd lo = Eigen::VectorXd::Constant(2, -1.0), hi = Eigen::VectorXd::Constant(2, 1.0);
  const CertificateResult dense = certify_region(ev, lo, hi, 0.0, 1.0, 3.0, s);
  CHECK(dense.passed());  // the sampled certificate alone misses it
  s.local_search_starts = 4;
  const CertificateResult local = certify_region(ev, lo, hi, 0.0, 1.0, 3.0, s);
  CHECK_FALSE(local.passed());
  CHECK(local.local_evaluations > 0);
  CHECK(local.local_worst_margin == Approx(-1e-4).margin(1e-7));
  CHECK((local.local_worst_point - c).norm() < 1e-3);
  CHECK(local.worst_margin == local.local_worst_margin);
  // The violation joins the worst list (the exchange loop adds it as a sample).
  REQUIRE_FALSE(local.worst_condition.empty());
  CHECK(local.worst_condition.front().margin < 0.0);
}
