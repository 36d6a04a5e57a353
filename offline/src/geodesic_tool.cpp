#include "ccmkit/offline/geodesic_tool.hpp"

#include <cmath>
#include <stdexcept>

#include "ccmkit/offline/metric_io.hpp"

namespace ccmkit::offline {
namespace {

template <int NX>
GeodesicReport solve_nx(const ccm::MetricFileData& data, const Eigen::VectorXd& from, const Eigen::VectorXd& to,
                        const ccm::GeodesicSettings& settings, ccm::GeodesicBackend backend, int samples) {
  using State = Vec<double, NX>;
  const auto metric = ccm::to_polynomial_metric<double, NX, kVerifyMaxTerms>(data);
  const ccm::GeodesicSolver<double, NX, kGeodesicMaxDegree, kGeodesicMaxNodes> solver(settings);
  const State a = from, b = to;
  ccm::GeodesicResult<double, NX, kGeodesicMaxDegree> res;
  ccm::solve_geodesic(backend, solver, metric, a, b, nullptr, res);
  GeodesicReport r;
  r.energy = res.energy;
  r.validity = res.validity;
  r.converged = res.converged;
  r.metric_positive_definite = res.metric_positive_definite;
  r.iterations = res.iterations;
  // Straight-line energy with the same quadrature (degree-1 curve).
  ccm::GeodesicSettings line = settings;
  line.degree = 1;
  line.nodes = settings.nodes;
  const ccm::GeodesicSolver<double, NX, kGeodesicMaxDegree, kGeodesicMaxNodes> line_solver(line);
  double e_line = 0.0;
  r.straight_line_energy = line_solver.energy_and_gradient(metric, a, b, nullptr, e_line, nullptr) ? e_line : INFINITY;
  for (int k = 0; k < samples; ++k) {
    const double s = samples == 1 ? 0.0 : static_cast<double>(k) / static_cast<double>(samples - 1);
    State g, gs;
    res.evaluate(s, g, gs);
    r.s.push_back(s);
    r.gamma.emplace_back(g);
    r.gamma_s.emplace_back(gs);
  }
  return r;
}

std::vector<double> to_std(const Eigen::VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

}  // namespace

ccm::GeodesicBackend parse_geodesic_backend(const std::string& name) {
  if (name == "builtin") return ccm::GeodesicBackend::Builtin;
  if (name == "nlopt") return ccm::GeodesicBackend::NLopt;
  if (name == "ceres") return ccm::GeodesicBackend::Ceres;
  throw std::invalid_argument("geodesic back end '" + name + "', expected builtin, nlopt or ceres");
}

GeodesicReport compute_geodesic(const ccm::MetricFileData& data, const Eigen::VectorXd& from, const Eigen::VectorXd& to,
                                const ccm::GeodesicSettings& settings, ccm::GeodesicBackend backend, int samples) {
  ccm::validate_metric_data(data);
  if (from.size() != data.nx || to.size() != data.nx)
    throw std::invalid_argument("geodesic: --from has " + std::to_string(from.size()) + " and --to " +
                                std::to_string(to.size()) + " values, expected nx = " + std::to_string(data.nx));
  if (!from.allFinite() || !to.allFinite()) throw std::invalid_argument("geodesic: --from/--to must be finite");
  if (samples < 2 || samples > 10000)
    throw std::invalid_argument("geodesic: samples = " + std::to_string(samples) + ", expected 2..10000");
  if (!ccm::geodesic_backend_available(backend))
    throw std::invalid_argument(std::string("geodesic: back end ") + ccm::to_string(backend) + " is not in this build");
  switch (data.nx) {
    case 2: return solve_nx<2>(data, from, to, settings, backend, samples);
    case 3: return solve_nx<3>(data, from, to, settings, backend, samples);
    case 4: return solve_nx<4>(data, from, to, settings, backend, samples);
    case 6: return solve_nx<6>(data, from, to, settings, backend, samples);
    default: break;
  }
  throw std::invalid_argument("geodesic: nx = " + std::to_string(data.nx) + " not supported (2, 3, 4, 6)");
}

nlohmann::json geodesic_report_json(const GeodesicReport& r, const ccm::MetricFileData& data, const Eigen::VectorXd& from,
                                    const Eigen::VectorXd& to, const ccm::GeodesicSettings& settings,
                                    ccm::GeodesicBackend backend) {
  nlohmann::json j;
  j["system"] = data.system_name;
  j["from"] = to_std(from);
  j["to"] = to_std(to);
  j["energy"] = r.energy;
  j["straight_line_energy"] = r.straight_line_energy;
  j["validity"] = r.validity;
  j["converged"] = r.converged;
  j["metric_positive_definite"] = r.metric_positive_definite;
  j["iterations"] = r.iterations;
  j["backend"] = ccm::to_string(backend);
  j["degree"] = settings.degree;
  j["nodes"] = settings.nodes;
  nlohmann::json curve;
  curve["s"] = r.s;
  curve["gamma"] = nlohmann::json::array();
  curve["gamma_s"] = nlohmann::json::array();
  for (std::size_t k = 0; k < r.s.size(); ++k) {
    curve["gamma"].push_back(to_std(r.gamma[k]));
    curve["gamma_s"].push_back(to_std(r.gamma_s[k]));
  }
  j["curve"] = curve;
  return j;
}

}  // namespace ccmkit::offline
