// Metric file format v1: round trip and every validation rule.

#include <catch2/catch.hpp>
#include <cstdio>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "metric_fixtures.hpp"

using namespace ccmkit;
using nlohmann::json;
using Catch::Matchers::Contains;

namespace {
json valid_json() { return ccm::to_metric_json(test::quadratic_metric_data()); }

void expect_rejected(const std::function<void(json&)>& edit, const std::string& field) {
  json j = valid_json();
  edit(j);
  REQUIRE_THROWS_AS(ccm::parse_metric_json(j), ccm::MetricFileError);
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(j), Contains(field));
}
}  // namespace

TEST_CASE("metric file round trip is exact", "[ccm][metric_file]") {
  const auto d = test::quadratic_metric_data();
  const std::string path = "test_ccm_metric_roundtrip.json";
  ccm::save_metric_file(d, path);
  const auto e = ccm::load_metric_file(path, ccm::signature_of<Manchester3<double>>());
  std::remove(path.c_str());
  REQUIRE(e.system_name == d.system_name);
  REQUIRE(e.nx == 3);
  REQUIRE(e.nu == 1);
  REQUIRE(e.depends_on == d.depends_on);
  REQUIRE(e.exponents == d.exponents);
  REQUIRE(e.coefficients.size() == d.coefficients.size());
  for (std::size_t i = 0; i < d.coefficients.size(); ++i) REQUIRE(e.coefficients[i] == d.coefficients[i]);
  REQUIRE(e.rho.has_value());
  REQUIRE(e.rho->coefficients == d.rho->coefficients);
  REQUIRE(e.lambda == d.lambda);
  REQUIRE(e.eps == d.eps);
  REQUIRE(e.w_lower == d.w_lower);
  REQUIRE(e.w_upper == d.w_upper);
  REQUIRE(e.region_lower == d.region_lower);
  REQUIRE(e.region_upper == d.region_upper);
  REQUIRE(e.certificate.points_checked == d.certificate.points_checked);
  REQUIRE(e.certificate.date == d.certificate.date);
  REQUIRE(e.certificate.command == d.certificate.command);
  REQUIRE(e.certificate.checker == d.certificate.checker);
  // rho may be null (the digest covers rho: drop it for this edit)
  json j = valid_json();
  j["certificate"].erase("digest");
  j["rho"] = nullptr;
  REQUIRE_FALSE(ccm::parse_metric_json(j).rho.has_value());
  j.erase("rho");
  REQUIRE_FALSE(ccm::parse_metric_json(j).rho.has_value());
}

TEST_CASE("metric file validation names the bad field", "[ccm][metric_file]") {
  expect_rejected([](json& j) { j["format"] = "something-else"; }, "format");
  expect_rejected([](json& j) { j["version"] = 2; }, "version");
  expect_rejected([](json& j) { j.erase("version"); }, "version");
  expect_rejected([](json& j) { j["system"].erase("nx"); }, "system.nx");
  expect_rejected([](json& j) { j["system"]["nx"] = "3"; }, "system.nx");
  expect_rejected([](json& j) { j["system"]["nu"] = 4; }, "system.nu");
  expect_rejected([](json& j) { j["metric"]["type"] = "primal"; }, "metric.type");
  expect_rejected([](json& j) { j["metric"]["depends_on"] = {0, 0}; }, "metric.depends_on[1]");
  expect_rejected([](json& j) { j["metric"]["depends_on"] = {0, 3}; }, "metric.depends_on[1]");
  expect_rejected([](json& j) { j["metric"]["exponents"][2] = {0, 1, 0}; }, "metric.exponents[2]");
  expect_rejected([](json& j) { j["metric"]["exponents"][2] = {0, -1}; }, "metric.exponents[2][1]");
  expect_rejected([](json& j) { j["metric"]["exponents"][2] = {1, 0}; }, "metric.exponents[2]");  // duplicate
  expect_rejected([](json& j) { j["metric"]["exponents"][2] = {0, 1.5}; }, "metric.exponents[2][1]");
  expect_rejected([](json& j) { j["metric"]["coefficients"].erase(5); }, "metric.coefficients");
  expect_rejected([](json& j) { j["metric"]["coefficients"][1][0] = {0.3, 0.1}; }, "metric.coefficients[1][0]");
  expect_rejected([](json& j) { j["metric"]["coefficients"][1][0][1] = 0.1 + 1e-9; }, "metric.coefficients[1]");
  expect_rejected([](json& j) { j["metric"]["coefficients"][1][0][1] = "x"; }, "metric.coefficients[1][0][1]");
  expect_rejected([](json& j) { j["metric"]["coefficients"][0][0][0] = -4.0; }, "metric.coefficients");  // not PD
  expect_rejected([](json& j) { j["metric"]["coefficients"][3][0][0] = -2.0; }, "corner");  // PD at centre only
  expect_rejected([](json& j) { j["rho"]["depends_on"] = {5}; }, "rho.depends_on[0]");
  expect_rejected([](json& j) { j["rho"]["coefficients"] = {1.0}; }, "rho.coefficients");
  expect_rejected([](json& j) { j["lambda"] = 0.0; }, "lambda");
  expect_rejected([](json& j) { j["lambda"] = -1.0; }, "lambda");
  expect_rejected([](json& j) { j["w_lower"] = 0.0; }, "w_lower");
  expect_rejected([](json& j) { j["w_upper"] = 0.1; }, "w_upper");
  expect_rejected([](json& j) { j["eps"] = nullptr; }, "eps");
  expect_rejected([](json& j) { j["region"]["lower"][1] = 2.0; }, "region");
  expect_rejected([](json& j) { j["region"]["upper"] = {1.0, 2.0}; }, "region.upper");
  expect_rejected([](json& j) { j["certificate"].erase("date"); }, "certificate.date");
  expect_rejected([](json& j) { j["certificate"]["worst_point"] = {0.0}; }, "certificate.worst_point");
  expect_rejected([](json& j) { j.erase("certificate"); }, "certificate");
  REQUIRE_THROWS_WITH(ccm::parse_metric_string("{ not json"), Contains("not valid JSON"));
  REQUIRE_THROWS_WITH(ccm::load_metric_file("/nonexistent/metric.json"), Contains("cannot open"));
}

TEST_CASE("metric file must match the requested system", "[ccm][metric_file]") {
  const json j = valid_json();
  REQUIRE_NOTHROW(ccm::parse_metric_json(j, ccm::signature_of<Manchester3<double>>()));
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(j, ccm::signature_of<DoubleIntegrator<double>>()), Contains("system.name"));
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(j, ccm::SystemSignature{"manchester3", 4, 1}), Contains("system.nx"));
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(j, ccm::SystemSignature{"manchester3", 3, 2}), Contains("system.nu"));
  REQUIRE_THROWS_WITH((ccm::to_polynomial_metric<double, 4, 8>(test::quadratic_metric_data())), Contains("system.nx"));
  REQUIRE_THROWS_WITH((ccm::to_polynomial_metric<double, 3, 4>(test::quadratic_metric_data())), Contains("MaxTerms"));
}

TEST_CASE("save_metric_file refuses invalid data", "[ccm][metric_file]") {
  auto d = test::quadratic_metric_data();
  d.coefficients[2](0, 1) += 1e-6;
  REQUIRE_THROWS_WITH(ccm::save_metric_file(d, "never_written.json"), Contains("metric.coefficients[2]"));
  REQUIRE_FALSE(std::ifstream("never_written.json").good());
}

TEST_CASE("metric file digest: written, checked on load, refused after an edit unless trusted", "[ccm][metric_file]") {
  const json j = valid_json();
  const std::string digest = j["certificate"]["digest"].get<std::string>();
  REQUIRE(digest.rfind("fnv1a64:", 0) == 0);
  REQUIRE(digest.size() == 8 + 16);
  const auto d = ccm::parse_metric_json(j);
  REQUIRE(d.certificate.digest == digest);
  REQUIRE(ccm::metric_digest(d) == digest);  // recomputed from the parsed data: exact round trip
  for (const char* field : {"lambda", "eps", "w_lower", "w_upper"}) {
    json e = j;
    e[field] = e[field].get<double>() * 1.5;  // still a valid file
    INFO(field);
    REQUIRE_THROWS_WITH(ccm::parse_metric_json(e), Contains("certificate.digest") && Contains("edited after certification"));
    REQUIRE(ccm::parse_metric_json(e, std::nullopt, ccm::MetricLoadChecks::Trust).certificate.digest == digest);
  }
  json c = j;
  c["metric"]["coefficients"][0][0][0] = c["metric"]["coefficients"][0][0][0].get<double>() + 1e-3;
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(c), Contains("certificate.digest"));
  // A file without digest (earlier writers) loads as before.
  json old = j;
  old["certificate"].erase("digest");
  old["system"].erase("fingerprint");
  old["lambda"] = 5.0;
  REQUIRE(ccm::parse_metric_json(old).certificate.digest.empty());
}

TEST_CASE("metric file fingerprint: built-in model checked, other dynamics refused", "[ccm][metric_file]") {
  json j = valid_json();
  REQUIRE(j["system"].contains("fingerprint"));
  const auto fp = ccm::builtin_fingerprint("manchester3");
  REQUIRE(fp.has_value());
  REQUIRE(fp->points.size() == std::size_t(ccm::kFingerprintPoints));
  // Independent truth: the Manchester model's f at the first probe state.
  const Manchester3<double> m3;
  const Eigen::Vector3d x = fp->points[0];
  REQUIRE((fp->f[0] - Eigen::VectorXd(m3.f(x))).norm() == 0.0);
  for (const auto& p : fp->points) {
    REQUIRE((p.array() > m3.state_lower().array()).all());
    REQUIRE((p.array() < m3.state_upper().array()).all());
  }
  REQUIRE_FALSE(ccm::builtin_fingerprint("no_such_system").has_value());
  j["certificate"].erase("digest");
  json f = j;
  f["system"]["fingerprint"]["f"][2][1] = f["system"]["fingerprint"]["f"][2][1].get<double>() + 0.1;
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(f), Contains("system.fingerprint.f") && Contains("other dynamics"));
  json b = j;
  b["system"]["fingerprint"]["state_upper"][0] = 11.0;
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(b), Contains("state box"));
  json B = j;
  B["system"]["fingerprint"]["B"][0][2][0] = 2.0;
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(B), Contains("system.fingerprint.B"));
  json bad = j;
  bad["system"]["fingerprint"]["points"] = json::array();
  REQUIRE_THROWS_WITH(ccm::parse_metric_json(bad), Contains("system.fingerprint"));
  REQUIRE_NOTHROW(ccm::parse_metric_json(f, std::nullopt, ccm::MetricLoadChecks::Trust));
}
