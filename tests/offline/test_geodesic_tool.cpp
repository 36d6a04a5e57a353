// ccmkit geodesic: closed form for a constant metric, energy bounds for the polynomial metric, CLI.
#include <catch2/catch.hpp>
#include <Eigen/Dense>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <filesystem>
#include <fstream>
#include <string>
#include <sys/wait.h>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/geodesic_tool.hpp"

using namespace ccmkit::offline;
namespace ccm = ccmkit::ccm;

namespace {
const std::string kDir = CCMKIT_OFFLINE_METRICS_DIR;
}

TEST_CASE("Geodesic of the constant double-integrator metric is the straight line, E = dx^T M dx", "[offline][geodesic]") {
  const ccm::MetricFileData data = ccm::load_metric_file(kDir + "/double_integrator.json");
  Eigen::VectorXd a(4), b(4);
  a << 0.3, -1.0, 0.5, 0.0;
  b << 1.3, 2.0, -0.5, 1.0;
  const GeodesicReport r = compute_geodesic(data, a, b, ccm::GeodesicSettings{}, ccm::GeodesicBackend::Builtin, 5);
  const Eigen::MatrixXd M = data.coefficients[0].inverse();
  const Eigen::VectorXd dx = b - a;
  CHECK(r.converged);
  CHECK(r.energy == Approx(dx.dot(M * dx)).epsilon(1e-12));
  REQUIRE(r.gamma.size() == 5);
  CHECK((r.gamma[2] - 0.5 * (a + b)).norm() < 1e-12);
  CHECK((r.gamma_s[4] - dx).norm() < 1e-12);
}

TEST_CASE("Geodesic for the Manchester-3 metric: energy below the straight line, within the W bounds",
          "[offline][geodesic]") {
  const ccm::MetricFileData data = ccm::load_metric_file(kDir + "/manchester3.json");
  Eigen::VectorXd a(3), b(3);
  a << 0.0, 0.0, 0.0;
  b << 3.0, -2.0, 4.0;
  ccm::GeodesicSettings gs;
  gs.degree = 4;
  gs.nodes = 9;
  const GeodesicReport r = compute_geodesic(data, a, b, gs, ccm::GeodesicBackend::Builtin, 11);
  CHECK(r.converged);
  CHECK(r.metric_positive_definite);
  CHECK(r.energy <= r.straight_line_energy * (1.0 + 1e-12));
  // w_lower I <= W <= w_upper I on the region  =>  |dx|^2 / w_upper <= E <= |dx|^2 / w_lower
  // (the second one because the straight line's energy is at most |dx|^2 / w_lower).
  const double d2 = (b - a).squaredNorm();
  CHECK(r.energy >= d2 / data.w_upper);
  CHECK(r.energy <= d2 / data.w_lower);
  CHECK(r.validity < 0.05);
  CHECK((r.gamma.front() - a).norm() < 1e-12);
  CHECK((r.gamma.back() - b).norm() < 1e-12);
}

TEST_CASE("Geodesic bad input", "[offline][geodesic]") {
  const ccm::MetricFileData data = ccm::load_metric_file(kDir + "/manchester3.json");
  const Eigen::VectorXd a = Eigen::VectorXd::Zero(3), bad = Eigen::VectorXd::Zero(2);
  CHECK_THROWS_WITH(compute_geodesic(data, a, bad, {}, ccm::GeodesicBackend::Builtin, 5), Catch::Contains("expected nx = 3"));
  Eigen::VectorXd nan = a;
  nan(1) = std::nan("");
  CHECK_THROWS_AS(compute_geodesic(data, a, nan, {}, ccm::GeodesicBackend::Builtin, 5), std::invalid_argument);
  CHECK_THROWS_WITH(parse_geodesic_backend("simplex"), Catch::Contains("'simplex'"));
}

TEST_CASE("ccmkit geodesic --json - prints the energy and curve as JSON", "[offline][geodesic][cli]") {
  const std::string out = (std::filesystem::temp_directory_path() / "ccmkit_geo.json").string();
  const std::string cmd = std::string("'") + CCMKIT_CLI_PATH + "' geodesic '" + kDir +
                          "/manchester3.json' --from 0,0,0 --to 1,1,1 --samples 4 --json '" + out + "' > /dev/null";
  REQUIRE(std::system(cmd.c_str()) == 0);
  std::ifstream f(out);
  const nlohmann::json j = nlohmann::json::parse(f);
  CHECK(j.at("energy").get<double>() > 0.0);
  CHECK(j.at("curve").at("gamma").size() == 4);
  CHECK(j.at("converged").get<bool>());
  const std::string bad = std::string("'") + CCMKIT_CLI_PATH + "' geodesic '" + kDir +
                          "/manchester3.json' --from 0,0 --to 1,1,1 > /dev/null 2>&1";
  const int st = std::system(bad.c_str());
  CHECK(WEXITSTATUS(st) == 2);
}
