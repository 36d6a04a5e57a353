#pragma once
// The ccmkit metric file, format "ccmkit-metric" version 1 (see docs/metric_format.md, agreed
// with the offline synthesiser). Host-only. Loading validates everything and throws
// MetricFileError (a std::invalid_argument) naming the JSON field; saving validates first, so a
// file written by save_metric_file always loads.
//
// Units: raw state coordinates. W(x) = sum_i coefficients[i] * prod_a x_{depends_on[a]}^exponents[i][a].
//
// Refusing misuse (both fields optional, so files of earlier writers still load):
// - system.fingerprint: the model's identity beyond its name (dimensions, state box, f and B at a
//   few probe states). The writer adds it for built-in systems (and the Python bindings for a
//   UserSystem); the reader compares a built-in system's file with the compiled model and throws
//   MetricFileError naming the first difference, so a metric for other dynamics under a built-in
//   name is refused.
// - certificate.digest: "fnv1a64:<16 hex digits>" over the file's canonical JSON without the digest
//   (nlohmann's dump() of to_metric_json; doubles round-trip exactly). The writer sets it; the reader
//   recomputes it and throws when they differ, so an edited lambda, eps, w_lower, w_upper, region or
//   coefficient is refused instead of silently claiming a certificate it does not have. It guards
//   against edits and mix-ups, not against an adversary (anyone can recompute it).
// MetricLoadChecks::Trust skips both comparisons (the explicit "I know" of a caller).

#include <nlohmann/json_fwd.hpp>
#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/ccm/metric.hpp"

namespace ccmkit::ccm {

/// Thrown for every invalid metric file / data; what() starts with the JSON field path.
class MetricFileError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Scalar polynomial rho(x) = sum_i coefficients[i] * monomial_i(x).
struct ScalarPolynomialData {
  std::vector<int> depends_on;
  std::vector<std::vector<int>> exponents;
  std::vector<double> coefficients;
};

struct MetricCertificate {
  long long points_checked = 0;
  double worst_margin = 0;  // >= 0: C1 and the bounds hold at every checked point
  Eigen::VectorXd worst_point;
  double condition_number = 0;
  std::string date;     // ISO 8601, UTC
  std::string command;  // command line that produced the metric
  std::string checker;  // e.g. "ccmkit-dense-check v1"
  std::string digest;   // "fnv1a64:..." as read (empty: the file has none); the writer recomputes it
};

/// The identity of a model beyond its name (see the header comment).
struct SystemFingerprint {
  Eigen::VectorXd state_lower, state_upper;  // the model's state box
  std::vector<Eigen::VectorXd> points;       // probe states inside the box
  std::vector<Eigen::VectorXd> f;            // f(points[k]), nx each
  std::vector<Eigen::MatrixXd> B;            // B(points[k]), nx x nu each
};

/// The probe states of a fingerprint: kFingerprintPoints deterministic, well-spread points strictly
/// inside [lower, upper] (no corner, no centre, where special structure might hide differences).
inline constexpr int kFingerprintPoints = 4;
std::vector<Eigen::VectorXd> fingerprint_points(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper);

/// The fingerprint of a built-in system, or nullopt when `name` is not one.
std::optional<SystemFingerprint> builtin_fingerprint(const std::string& name);

/// Throws MetricFileError (field system.fingerprint) when the file's fingerprint `file` differs from
/// the model's `model` (same probe points; relative tolerance 1e-6 on f and B, exact sizes and boxes
/// to 1e-9), naming the first difference; `model_label` says which model (e.g. "built-in 'pvtol'").
void check_fingerprint(const SystemFingerprint& file, const SystemFingerprint& model, const std::string& model_label);

/// How much load_metric_file / parse_metric_* check beyond the format.
enum class MetricLoadChecks {
  Digest,  // the certificate's digest and, for a built-in system's file, the fingerprint (default)
  Trust,   // neither: the caller vouches for the file (format checks still run)
};

/// Host-side contents of a metric file (dynamic sizes).
struct MetricFileData {
  std::string system_name;
  int nx = 0;
  int nu = 0;
  std::vector<int> depends_on;                 // distinct state indices < nx
  std::vector<std::vector<int>> exponents;     // one row per monomial, length depends_on.size()
  std::vector<Eigen::MatrixXd> coefficients;   // one symmetric nx x nx matrix per monomial
  std::optional<ScalarPolynomialData> rho;     // for the integral law
  double lambda = 0;
  double eps = 0;
  double w_lower = 0;
  double w_upper = 0;
  Eigen::VectorXd region_lower;
  Eigen::VectorXd region_upper;
  MetricCertificate certificate;
  std::optional<SystemFingerprint> fingerprint;  // system.fingerprint (nullopt: the file has none)
};

/// The system a file must be for (name and dimensions).
struct SystemSignature {
  std::string name;
  int nx = 0;
  int nu = 0;
};
template <class Sys>
SystemSignature signature_of() {
  return SystemSignature{Sys::name(), Sys::kNX, Sys::kNU};
}

/// Throws MetricFileError unless data is a valid metric (all checks of the format, including W
/// positive definite at the region's centre and corners) and, when given, is for `expected`.
void validate_metric_data(const MetricFileData& data, const std::optional<SystemSignature>& expected = std::nullopt);

MetricFileData parse_metric_json(const nlohmann::json& j, const std::optional<SystemSignature>& expected = std::nullopt,
                                 MetricLoadChecks checks = MetricLoadChecks::Digest);
MetricFileData parse_metric_string(const std::string& text,
                                   const std::optional<SystemSignature>& expected = std::nullopt,
                                   MetricLoadChecks checks = MetricLoadChecks::Digest);
MetricFileData load_metric_file(const std::string& path, const std::optional<SystemSignature>& expected = std::nullopt,
                                MetricLoadChecks checks = MetricLoadChecks::Digest);

/// The file's JSON: data.fingerprint when set, else a built-in system's fingerprint, and the
/// certificate's digest (data.certificate.digest is ignored and recomputed).
nlohmann::json to_metric_json(const MetricFileData& data);
/// The digest to_metric_json writes for `data` ("fnv1a64:" and 16 lower-case hex digits).
std::string metric_digest(const MetricFileData& data);
/// Validates, then writes pretty-printed JSON (doubles with full round-trip precision).
void save_metric_file(const MetricFileData& data, const std::string& path);

/// Fixed-size evaluator from file data. Throws MetricFileError when nx != NX or there are more
/// monomials than MaxTerms or an exponent above kMaxExponent.
template <class S, int NX, int MaxTerms>
PolynomialDualMetric<S, NX, MaxTerms> to_polynomial_metric(const MetricFileData& data) {
  validate_metric_data(data);
  if (data.nx != NX)
    throw MetricFileError("system.nx: file has nx = " + std::to_string(data.nx) + ", the evaluator expects " +
                          std::to_string(NX));
  auto fill_basis = [](MonomialBasis<NX, MaxTerms>& b, const std::vector<int>& dep,
                       const std::vector<std::vector<int>>& ex, const std::string& field) {
    if (ex.size() > std::size_t(MaxTerms))
      throw MetricFileError(field + ".exponents: " + std::to_string(ex.size()) +
                            " monomials, the evaluator holds at most MaxTerms = " + std::to_string(MaxTerms));
    b.n_terms = int(ex.size());
    b.n_dep = int(dep.size());
    for (std::size_t a = 0; a < dep.size(); ++a) b.dep[a] = dep[a];
    for (std::size_t i = 0; i < ex.size(); ++i)
      for (std::size_t a = 0; a < dep.size(); ++a) {
        if (ex[i][a] > kMaxExponent)
          throw MetricFileError(field + ".exponents[" + std::to_string(i) + "][" + std::to_string(a) +
                                "]: exponent " + std::to_string(ex[i][a]) + " exceeds kMaxExponent = " +
                                std::to_string(kMaxExponent));
        b.exponent[i][a] = ex[i][a];
      }
  };
  PolynomialDualMetric<S, NX, MaxTerms> m;
  fill_basis(m.basis, data.depends_on, data.exponents, "metric");
  for (int i = 0; i < MaxTerms; ++i) m.coefficient[i].setZero();
  for (std::size_t i = 0; i < data.coefficients.size(); ++i)
    m.coefficient[i] = data.coefficients[i].template cast<S>();
  if (data.rho) {
    m.has_rho = true;
    fill_basis(m.rho_basis, data.rho->depends_on, data.rho->exponents, "rho");
    for (std::size_t i = 0; i < data.rho->coefficients.size(); ++i) m.rho_coefficient[i] = S(data.rho->coefficients[i]);
  }
  m.lambda = S(data.lambda);
  m.eps = S(data.eps);
  m.w_lower = S(data.w_lower);
  m.w_upper = S(data.w_upper);
  m.region_lower = data.region_lower.template cast<S>();
  m.region_upper = data.region_upper.template cast<S>();
  return m;
}

}  // namespace ccmkit::ccm
