// Reader / writer / validator of the ccmkit metric file (format "ccmkit-metric", version 1).

#include "ccmkit/ccm/metric_file.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "ccmkit/systems/atomic_file.hpp"
#include "ccmkit/systems/builtin_systems.hpp"

namespace ccmkit::ccm {
namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& field, const std::string& what) { throw MetricFileError(field + ": " + what); }

std::string num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

// key and path are C strings, not std::string: every caller passes literals, and binding the returned
// reference while a std::string temporary argument dies trips GCC 13's -Wdangling-reference.
const json& member(const json& obj, const char* key, const char* path) {
  if (!obj.is_object()) fail(path, "expected a JSON object");
  const auto it = obj.find(key);
  if (it == obj.end()) fail(std::string(path) + "." + key, "missing field");
  return *it;
}

double get_number(const json& v, const std::string& path) {
  if (!v.is_number()) fail(path, "expected a number, got " + std::string(v.type_name()));
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(path, "not a finite number");
  return d;
}

long long get_integer(const json& v, const std::string& path) {
  if (!v.is_number_integer()) fail(path, "expected an integer, got " + v.dump());
  return v.get<long long>();
}

std::string get_string(const json& v, const std::string& path) {
  if (!v.is_string()) fail(path, "expected a string, got " + std::string(v.type_name()));
  return v.get<std::string>();
}

std::vector<int> get_int_array(const json& v, const std::string& path) {
  if (!v.is_array()) fail(path, "expected an array of integers");
  std::vector<int> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const long long x = get_integer(v[i], path + "[" + std::to_string(i) + "]");
    if (x < -1000000 || x > 1000000) fail(path + "[" + std::to_string(i) + "]", "integer out of range");
    out.push_back(int(x));
  }
  return out;
}

Eigen::VectorXd get_vector(const json& v, const std::string& path, int n) {
  if (!v.is_array()) fail(path, "expected an array of " + std::to_string(n) + " numbers");
  if (int(v.size()) != n) fail(path, "expected " + std::to_string(n) + " numbers, got " + std::to_string(v.size()));
  Eigen::VectorXd out(n);
  for (int i = 0; i < n; ++i) out(i) = get_number(v[std::size_t(i)], path + "[" + std::to_string(i) + "]");
  return out;
}

std::vector<std::vector<int>> get_exponents(const json& v, const std::string& path) {
  if (!v.is_array()) fail(path, "expected an array of exponent rows");
  std::vector<std::vector<int>> out;
  for (std::size_t i = 0; i < v.size(); ++i) out.push_back(get_int_array(v[i], path + "[" + std::to_string(i) + "]"));
  return out;
}

void check_depends_on(const std::vector<int>& dep, int nx, const std::string& path) {
  std::set<int> seen;
  for (std::size_t a = 0; a < dep.size(); ++a) {
    const std::string p = path + "[" + std::to_string(a) + "]";
    if (dep[a] < 0 || dep[a] >= nx)
      fail(p, "state index " + std::to_string(dep[a]) + " out of range [0, " + std::to_string(nx) + ")");
    if (!seen.insert(dep[a]).second) fail(p, "duplicate state index " + std::to_string(dep[a]));
  }
}

void check_exponents(const std::vector<std::vector<int>>& ex, std::size_t n_dep, const std::string& path) {
  if (ex.empty()) fail(path, "needs at least one monomial");
  std::set<std::vector<int>> seen;
  for (std::size_t i = 0; i < ex.size(); ++i) {
    const std::string p = path + "[" + std::to_string(i) + "]";
    if (ex[i].size() != n_dep)
      fail(p, "row has " + std::to_string(ex[i].size()) + " exponents, expected len(depends_on) = " +
                  std::to_string(n_dep));
    for (std::size_t a = 0; a < ex[i].size(); ++a)
      if (ex[i][a] < 0) fail(p + "[" + std::to_string(a) + "]", "negative exponent " + std::to_string(ex[i][a]));
    if (!seen.insert(ex[i]).second) fail(p, "duplicate monomial");
  }
}

// Monomial value with the exponents of the data format (dynamic sizes).
double monomial(const Eigen::VectorXd& x, const std::vector<int>& dep, const std::vector<int>& e) {
  double v = 1;
  for (std::size_t a = 0; a < dep.size(); ++a) v *= std::pow(x(dep[a]), e[a]);
  return v;
}

Eigen::MatrixXd W_at(const MetricFileData& d, const Eigen::VectorXd& x) {
  Eigen::MatrixXd W = Eigen::MatrixXd::Zero(d.nx, d.nx);
  for (std::size_t i = 0; i < d.coefficients.size(); ++i) W += d.coefficients[i] * monomial(x, d.depends_on, d.exponents[i]);
  return W;
}

void check_pd_at(const MetricFileData& d, const Eigen::VectorXd& x, const std::string& where) {
  const Eigen::MatrixXd W = W_at(d, x);
  Eigen::LLT<Eigen::MatrixXd> llt(W);
  if (llt.info() != Eigen::Success || !W.allFinite()) {
    std::ostringstream os;
    os << "W(x) is not positive definite at the region's " << where << " x = [" << x.transpose() << "]";
    fail("metric.coefficients", os.str());
  }
}

std::string vec_text(const Eigen::VectorXd& v) {
  std::ostringstream os;
  os.precision(6);
  os << "(";
  for (int i = 0; i < v.size(); ++i) os << (i ? ", " : "") << v(i);
  os << ")";
  return os.str();
}

/// FNV-1a, 64 bits.
std::string fnv1a64(const std::string& text) {
  unsigned long long h = 0xcbf29ce484222325ull;
  for (const unsigned char c : text) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  static const char* hex = "0123456789abcdef";
  std::string out = "fnv1a64:";
  for (int i = 15; i >= 0; --i) out += hex[(h >> (4 * i)) & 0xF];
  return out;
}

json vec_json(const Eigen::VectorXd& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}

json mat_json(const Eigen::MatrixXd& M) {
  json m = json::array();
  for (int r = 0; r < M.rows(); ++r) m.push_back(vec_json(M.row(r).transpose()));
  return m;
}

/// to_metric_json without the digest.
json metric_json_without_digest(const MetricFileData& d);

void check_fingerprint_sizes(const SystemFingerprint& fp, int nx, int nu) {
  const std::string p = "system.fingerprint";
  if (fp.state_lower.size() != nx || fp.state_upper.size() != nx) fail(p + ".state_lower/state_upper", "expected nx numbers each");
  if (fp.points.empty() || fp.points.size() > 64) fail(p + ".points", "expected 1..64 probe states");
  if (fp.f.size() != fp.points.size() || fp.B.size() != fp.points.size())
    fail(p, "points, f and B must have the same length");
  for (std::size_t k = 0; k < fp.points.size(); ++k) {
    const std::string i = "[" + std::to_string(k) + "]";
    if (fp.points[k].size() != nx || !fp.points[k].allFinite()) fail(p + ".points" + i, "expected nx finite numbers");
    if (fp.f[k].size() != nx || !fp.f[k].allFinite()) fail(p + ".f" + i, "expected nx finite numbers");
    if (fp.B[k].rows() != nx || fp.B[k].cols() != nu || !fp.B[k].allFinite())
      fail(p + ".B" + i, "expected an nx x nu matrix of finite numbers");
  }
}

}  // namespace

std::vector<Eigen::VectorXd> fingerprint_points(const Eigen::VectorXd& lower, const Eigen::VectorXd& upper) {
  // Fractions 0.1 + 0.8 * frac(0.5 + 0.618034 k + 0.414214 i): spread, distinct per state and point.
  std::vector<Eigen::VectorXd> pts;
  for (int k = 0; k < kFingerprintPoints; ++k) {
    Eigen::VectorXd x(lower.size());
    for (int i = 0; i < lower.size(); ++i) {
      const double t = 0.5 + 0.6180339887 * (k + 1) + 0.4142135624 * i;
      const double frac = 0.1 + 0.8 * (t - std::floor(t));
      x(i) = lower(i) + (upper(i) - lower(i)) * frac;
    }
    pts.push_back(x);
  }
  return pts;
}

std::optional<SystemFingerprint> builtin_fingerprint(const std::string& name) {
  const auto names = builtin_system_names();
  if (std::find(names.begin(), names.end(), name) == names.end()) return std::nullopt;
  return visit_builtin_system(name, [](auto sys) {
    SystemFingerprint fp;
    fp.state_lower = sys.state_lower();
    fp.state_upper = sys.state_upper();
    fp.points = fingerprint_points(fp.state_lower, fp.state_upper);
    for (const auto& p : fp.points) {
      typename decltype(sys)::State x = p;
      fp.f.push_back(Eigen::VectorXd(sys.f(x)));
      fp.B.push_back(Eigen::MatrixXd(sys.B(x)));
    }
    return fp;
  });
}

void check_fingerprint(const SystemFingerprint& file, const SystemFingerprint& model, const std::string& model_label) {
  const std::string p = "system.fingerprint";
  auto close = [](const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, double rel) {
    return a.rows() == b.rows() && a.cols() == b.cols() &&
           ((a - b).cwiseAbs().array() <= rel * (1.0 + b.cwiseAbs().array())).all();
  };
  if (!close(file.state_lower, model.state_lower, 1e-9) || !close(file.state_upper, model.state_upper, 1e-9))
    fail(p, "the file's system has the state box " + vec_text(file.state_lower) + " .. " + vec_text(file.state_upper) +
                ", " + model_label + " has " + vec_text(model.state_lower) + " .. " + vec_text(model.state_upper) +
                ": the metric is for another model");
  if (file.points.size() != model.points.size()) fail(p + ".points", "the probe states differ from " + model_label + "'s");
  for (std::size_t k = 0; k < file.points.size(); ++k) {
    if (!close(file.points[k], model.points[k], 1e-9)) fail(p + ".points", "the probe states differ from " + model_label + "'s");
    if (!close(file.f[k], model.f[k], 1e-6))
      fail(p + ".f", "at x = " + vec_text(file.points[k]) + " the file's system has f = " + vec_text(file.f[k]) + ", " +
                         model_label + " has " + vec_text(model.f[k]) + ": the metric is for other dynamics");
    if (!close(file.B[k], model.B[k], 1e-6))
      fail(p + ".B", "at x = " + vec_text(file.points[k]) + " the file's input matrix differs from " + model_label +
                         "'s: the metric is for other dynamics");
  }
}

void validate_metric_data(const MetricFileData& d, const std::optional<SystemSignature>& expected) {
  if (d.system_name.empty()) fail("system.name", "empty system name");
  if (d.nx < 1) fail("system.nx", "must be >= 1, got " + std::to_string(d.nx));
  if (d.nu < 1 || d.nu > d.nx) fail("system.nu", "must be in [1, nx], got " + std::to_string(d.nu));
  if (expected) {
    if (d.system_name != expected->name)
      fail("system.name", "file is for system '" + d.system_name + "', expected '" + expected->name + "'");
    if (d.nx != expected->nx)
      fail("system.nx", "file has nx = " + std::to_string(d.nx) + ", system '" + expected->name + "' has " +
                            std::to_string(expected->nx));
    if (d.nu != expected->nu)
      fail("system.nu", "file has nu = " + std::to_string(d.nu) + ", system '" + expected->name + "' has " +
                            std::to_string(expected->nu));
  }
  check_depends_on(d.depends_on, d.nx, "metric.depends_on");
  check_exponents(d.exponents, d.depends_on.size(), "metric.exponents");
  if (d.coefficients.size() != d.exponents.size())
    fail("metric.coefficients", "has " + std::to_string(d.coefficients.size()) + " matrices, expected one per monomial (" +
                                    std::to_string(d.exponents.size()) + ")");
  for (std::size_t i = 0; i < d.coefficients.size(); ++i) {
    const std::string p = "metric.coefficients[" + std::to_string(i) + "]";
    const Eigen::MatrixXd& C = d.coefficients[i];
    if (C.rows() != d.nx || C.cols() != d.nx)
      fail(p, "is " + std::to_string(C.rows()) + " x " + std::to_string(C.cols()) + ", expected nx x nx = " +
                  std::to_string(d.nx) + " x " + std::to_string(d.nx));
    if (!C.allFinite()) fail(p, "contains a non-finite number");
    const double scale = std::max(1.0, C.cwiseAbs().maxCoeff());
    const double asym = (C - C.transpose()).cwiseAbs().maxCoeff();
    if (asym > 1e-12 * scale) fail(p, "not symmetric (max |C - C^T| = " + num(asym) + ")");
  }
  if (d.rho) {
    check_depends_on(d.rho->depends_on, d.nx, "rho.depends_on");
    check_exponents(d.rho->exponents, d.rho->depends_on.size(), "rho.exponents");
    if (d.rho->coefficients.size() != d.rho->exponents.size())
      fail("rho.coefficients", "has " + std::to_string(d.rho->coefficients.size()) +
                                   " numbers, expected one per monomial (" + std::to_string(d.rho->exponents.size()) + ")");
    for (std::size_t i = 0; i < d.rho->coefficients.size(); ++i)
      if (!std::isfinite(d.rho->coefficients[i])) fail("rho.coefficients[" + std::to_string(i) + "]", "not finite");
  }
  if (!std::isfinite(d.lambda) || !(d.lambda > 0)) fail("lambda", "must be > 0, got " + num(d.lambda));
  if (!std::isfinite(d.eps) || d.eps < 0) fail("eps", "must be >= 0, got " + num(d.eps));
  if (!std::isfinite(d.w_lower) || !(d.w_lower > 0)) fail("w_lower", "must be > 0, got " + num(d.w_lower));
  if (!std::isfinite(d.w_upper) || d.w_upper < d.w_lower)
    fail("w_upper", "must be >= w_lower = " + num(d.w_lower) + ", got " + num(d.w_upper));
  if (d.region_lower.size() != d.nx) fail("region.lower", "expected " + std::to_string(d.nx) + " numbers");
  if (d.region_upper.size() != d.nx) fail("region.upper", "expected " + std::to_string(d.nx) + " numbers");
  for (int i = 0; i < d.nx; ++i) {
    if (!std::isfinite(d.region_lower(i))) fail("region.lower[" + std::to_string(i) + "]", "not finite");
    if (!std::isfinite(d.region_upper(i))) fail("region.upper[" + std::to_string(i) + "]", "not finite");
    if (!(d.region_lower(i) < d.region_upper(i)))
      fail("region", "lower[" + std::to_string(i) + "] = " + num(d.region_lower(i)) + " is not < upper[" +
                         std::to_string(i) + "] = " + num(d.region_upper(i)));
  }
  const MetricCertificate& c = d.certificate;
  if (c.points_checked < 0) fail("certificate.points_checked", "must be >= 0");
  if (!std::isfinite(c.worst_margin)) fail("certificate.worst_margin", "not finite");
  if (c.worst_point.size() != d.nx) fail("certificate.worst_point", "expected " + std::to_string(d.nx) + " numbers");
  if (!c.worst_point.allFinite()) fail("certificate.worst_point", "contains a non-finite number");
  if (!std::isfinite(c.condition_number)) fail("certificate.condition_number", "not finite");
  if (d.fingerprint) check_fingerprint_sizes(*d.fingerprint, d.nx, d.nu);

  // W positive definite at the centre and at the corners of the depends_on variables (all 2^k of
  // them for k <= 10; above that a deterministic subset of 1024 corners).
  const Eigen::VectorXd centre = 0.5 * (d.region_lower + d.region_upper);
  check_pd_at(d, centre, "centre");
  const std::size_t k = d.depends_on.size();
  const unsigned long long n_corners = k <= 10 ? (1ull << k) : 1024ull;
  unsigned long long lcg = 0x9E3779B97F4A7C15ull;
  for (unsigned long long c_i = 0; c_i < n_corners; ++c_i) {
    unsigned long long bits = c_i;
    if (k > 10) {
      lcg = lcg * 6364136223846793005ull + 1442695040888963407ull;
      bits = lcg;
    }
    Eigen::VectorXd x = centre;
    for (std::size_t a = 0; a < k; ++a) {
      const int s = d.depends_on[a];
      x(s) = ((bits >> (a % 64)) & 1ull) ? d.region_upper(s) : d.region_lower(s);
    }
    check_pd_at(d, x, "corner");
  }
}

MetricFileData parse_metric_json(const json& j, const std::optional<SystemSignature>& expected, MetricLoadChecks checks) {
  if (!j.is_object()) fail("(root)", "expected a JSON object");
  MetricFileData d;
  const std::string format = get_string(member(j, "format", ""), "format");
  if (format != "ccmkit-metric") fail("format", "unknown format '" + format + "', expected 'ccmkit-metric'");
  const long long version = get_integer(member(j, "version", ""), "version");
  if (version != 1) fail("version", "unsupported version " + std::to_string(version) + ", this reader reads version 1");

  const json& sys = member(j, "system", "");
  d.system_name = get_string(member(sys, "name", "system"), "system.name");
  const long long nx = get_integer(member(sys, "nx", "system"), "system.nx");
  const long long nu = get_integer(member(sys, "nu", "system"), "system.nu");
  if (nx < 1 || nx > 1000) fail("system.nx", "must be in [1, 1000], got " + std::to_string(nx));
  if (nu < 1 || nu > nx) fail("system.nu", "must be in [1, nx], got " + std::to_string(nu));
  d.nx = int(nx);
  d.nu = int(nu);
  const auto fp_it = sys.find("fingerprint");
  if (fp_it != sys.end() && !fp_it->is_null()) {
    const json& fj = *fp_it;
    const std::string p = "system.fingerprint";
    SystemFingerprint fp;
    fp.state_lower = get_vector(member(fj, "state_lower", "system.fingerprint"), p + ".state_lower", d.nx);
    fp.state_upper = get_vector(member(fj, "state_upper", "system.fingerprint"), p + ".state_upper", d.nx);
    const json& pts = member(fj, "points", "system.fingerprint");
    const json& fs = member(fj, "f", "system.fingerprint");
    const json& Bs = member(fj, "B", "system.fingerprint");
    if (!pts.is_array()) fail(p + ".points", "expected an array of probe states");
    if (!fs.is_array()) fail(p + ".f", "expected an array of drift vectors f(points[k])");
    if (!Bs.is_array()) fail(p + ".B", "expected an array of input matrices B(points[k])");
    if (pts.size() != fs.size() || pts.size() != Bs.size() || pts.empty() || pts.size() > 64)
      fail(p, "points, f and B must be arrays of the same length (1..64)");
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const std::string i = "[" + std::to_string(k) + "]";
      fp.points.push_back(get_vector(pts[k], p + ".points" + i, d.nx));
      fp.f.push_back(get_vector(fs[k], p + ".f" + i, d.nx));
      const json& Bj = Bs[k];
      if (!Bj.is_array() || int(Bj.size()) != d.nx) fail(p + ".B" + i, "expected nx rows of nu numbers");
      Eigen::MatrixXd B(d.nx, d.nu);
      for (int r = 0; r < d.nx; ++r)
        B.row(r) = get_vector(Bj[std::size_t(r)], p + ".B" + i + "[" + std::to_string(r) + "]", d.nu).transpose();
      fp.B.push_back(B);
    }
    d.fingerprint = fp;
  }

  const json& met = member(j, "metric", "");
  const std::string type = get_string(member(met, "type", "metric"), "metric.type");
  if (type != "dual_polynomial") fail("metric.type", "unknown type '" + type + "', expected 'dual_polynomial'");
  d.depends_on = get_int_array(member(met, "depends_on", "metric"), "metric.depends_on");
  check_depends_on(d.depends_on, d.nx, "metric.depends_on");
  d.exponents = get_exponents(member(met, "exponents", "metric"), "metric.exponents");
  check_exponents(d.exponents, d.depends_on.size(), "metric.exponents");
  const json& coefs = member(met, "coefficients", "metric");
  if (!coefs.is_array()) fail("metric.coefficients", "expected an array of nx x nx matrices");
  for (std::size_t i = 0; i < coefs.size(); ++i) {
    const std::string p = "metric.coefficients[" + std::to_string(i) + "]";
    const json& Cj = coefs[i];
    if (!Cj.is_array() || int(Cj.size()) != d.nx)
      fail(p, "expected " + std::to_string(d.nx) + " rows of " + std::to_string(d.nx) + " numbers");
    Eigen::MatrixXd C(d.nx, d.nx);
    for (int r = 0; r < d.nx; ++r) C.row(r) = get_vector(Cj[std::size_t(r)], p + "[" + std::to_string(r) + "]", d.nx).transpose();
    d.coefficients.push_back(C);
  }

  const auto rho_it = j.find("rho");
  if (rho_it != j.end() && !rho_it->is_null()) {
    const json& r = *rho_it;
    ScalarPolynomialData rho;
    rho.depends_on = get_int_array(member(r, "depends_on", "rho"), "rho.depends_on");
    rho.exponents = get_exponents(member(r, "exponents", "rho"), "rho.exponents");
    const json& rc = member(r, "coefficients", "rho");
    if (!rc.is_array()) fail("rho.coefficients", "expected an array of numbers");
    for (std::size_t i = 0; i < rc.size(); ++i) rho.coefficients.push_back(get_number(rc[i], "rho.coefficients[" + std::to_string(i) + "]"));
    d.rho = rho;
  }

  d.lambda = get_number(member(j, "lambda", ""), "lambda");
  d.eps = get_number(member(j, "eps", ""), "eps");
  d.w_lower = get_number(member(j, "w_lower", ""), "w_lower");
  d.w_upper = get_number(member(j, "w_upper", ""), "w_upper");
  const json& reg = member(j, "region", "");
  d.region_lower = get_vector(member(reg, "lower", "region"), "region.lower", d.nx);
  d.region_upper = get_vector(member(reg, "upper", "region"), "region.upper", d.nx);

  const json& cert = member(j, "certificate", "");
  d.certificate.points_checked = get_integer(member(cert, "points_checked", "certificate"), "certificate.points_checked");
  d.certificate.worst_margin = get_number(member(cert, "worst_margin", "certificate"), "certificate.worst_margin");
  d.certificate.worst_point = get_vector(member(cert, "worst_point", "certificate"), "certificate.worst_point", d.nx);
  d.certificate.condition_number =
      get_number(member(cert, "condition_number", "certificate"), "certificate.condition_number");
  d.certificate.date = get_string(member(cert, "date", "certificate"), "certificate.date");
  d.certificate.command = get_string(member(cert, "command", "certificate"), "certificate.command");
  d.certificate.checker = get_string(member(cert, "checker", "certificate"), "certificate.checker");
  const auto dig_it = cert.find("digest");
  if (dig_it != cert.end() && !dig_it->is_null()) d.certificate.digest = get_string(*dig_it, "certificate.digest");

  validate_metric_data(d, expected);
  if (checks == MetricLoadChecks::Trust) return d;
  if (!d.certificate.digest.empty()) {
    const std::string digest = metric_digest(d);
    if (digest != d.certificate.digest)
      fail("certificate.digest",
           "the file's content differs from what its certificate was computed for (digest " + d.certificate.digest +
               ", content " + digest + "): lambda, eps, w_lower, w_upper, the region, the coefficients or the system "
               "were edited after certification. Restore the file, re-certify it (ccmkit verify / Metric.verify, then "
               "save), or load it with trust (Python: load_metric(..., trust=True))");
  }
  if (d.fingerprint) {
    if (const auto builtin = builtin_fingerprint(d.system_name))
      check_fingerprint(*d.fingerprint, *builtin, "the built-in '" + d.system_name + "'");
  }
  return d;
}

MetricFileData parse_metric_string(const std::string& text, const std::optional<SystemSignature>& expected,
                                   MetricLoadChecks checks) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    // parse_error, and out_of_range for a number too large for a double (found by fuzz_metric_file).
    fail("(root)", std::string("not valid JSON: ") + e.what());
  }
  return parse_metric_json(j, expected, checks);
}

MetricFileData load_metric_file(const std::string& path, const std::optional<SystemSignature>& expected,
                                MetricLoadChecks checks) {
  std::ifstream in(path);
  if (!in) throw MetricFileError("(file): cannot open metric file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return parse_metric_string(ss.str(), expected, checks);
  } catch (const MetricFileError& e) {
    throw MetricFileError(std::string(e.what()) + " (in '" + path + "')");
  }
}

namespace {
json metric_json_without_digest(const MetricFileData& d) {
  validate_metric_data(d);
  json j;
  j["format"] = "ccmkit-metric";
  j["version"] = 1;
  j["system"] = {{"name", d.system_name}, {"nx", d.nx}, {"nu", d.nu}};
  const std::optional<SystemFingerprint> fp = d.fingerprint ? d.fingerprint : builtin_fingerprint(d.system_name);
  if (fp && fp->state_lower.size() == d.nx && (fp->B.empty() || fp->B[0].cols() == d.nu)) {
    json pts = json::array(), fs = json::array(), Bs = json::array();
    for (std::size_t k = 0; k < fp->points.size(); ++k) {
      pts.push_back(vec_json(fp->points[k]));
      fs.push_back(vec_json(fp->f[k]));
      Bs.push_back(mat_json(fp->B[k]));
    }
    j["system"]["fingerprint"] = {{"state_lower", vec_json(fp->state_lower)},
                                  {"state_upper", vec_json(fp->state_upper)},
                                  {"points", pts},
                                  {"f", fs},
                                  {"B", Bs}};
  }
  json coefs = json::array();
  for (const auto& C : d.coefficients) coefs.push_back(mat_json(C));
  j["metric"] = {{"type", "dual_polynomial"}, {"depends_on", d.depends_on}, {"exponents", d.exponents}, {"coefficients", coefs}};
  if (d.rho)
    j["rho"] = {{"depends_on", d.rho->depends_on}, {"exponents", d.rho->exponents}, {"coefficients", d.rho->coefficients}};
  else
    j["rho"] = nullptr;
  j["lambda"] = d.lambda;
  j["eps"] = d.eps;
  j["w_lower"] = d.w_lower;
  j["w_upper"] = d.w_upper;
  j["region"] = {{"lower", vec_json(d.region_lower)}, {"upper", vec_json(d.region_upper)}};
  const auto& c = d.certificate;
  j["certificate"] = {{"points_checked", c.points_checked}, {"worst_margin", c.worst_margin},
                      {"worst_point", vec_json(c.worst_point)}, {"condition_number", c.condition_number},
                      {"date", c.date},                         {"command", c.command},
                      {"checker", c.checker}};
  return j;
}
}  // namespace

std::string metric_digest(const MetricFileData& d) { return fnv1a64(metric_json_without_digest(d).dump()); }

json to_metric_json(const MetricFileData& d) {
  json j = metric_json_without_digest(d);
  j["certificate"]["digest"] = fnv1a64(j.dump());
  return j;
}

void save_metric_file(const MetricFileData& data, const std::string& path) {
  const json j = to_metric_json(data);
  // Temporary file + rename (atomic_file.hpp): a killed `ccmkit synthesize` never leaves a truncated
  // metric file, and a failed write (OutputFileError) leaves a previous file at `path` untouched.
  write_file_atomically(path, j.dump(2) + "\n");
}

}  // namespace ccmkit::ccm
