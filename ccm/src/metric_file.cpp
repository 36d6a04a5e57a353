// Reader / writer / validator of the ccmkit metric file (format "ccmkit-metric", version 1).

#include "ccmkit/ccm/metric_file.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "ccmkit/systems/atomic_file.hpp"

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

}  // namespace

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

MetricFileData parse_metric_json(const json& j, const std::optional<SystemSignature>& expected) {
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

  validate_metric_data(d, expected);
  return d;
}

MetricFileData parse_metric_string(const std::string& text, const std::optional<SystemSignature>& expected) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    // parse_error, and out_of_range for a number too large for a double (found by fuzz_metric_file).
    fail("(root)", std::string("not valid JSON: ") + e.what());
  }
  return parse_metric_json(j, expected);
}

MetricFileData load_metric_file(const std::string& path, const std::optional<SystemSignature>& expected) {
  std::ifstream in(path);
  if (!in) throw MetricFileError("(file): cannot open metric file '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return parse_metric_string(ss.str(), expected);
  } catch (const MetricFileError& e) {
    throw MetricFileError(std::string(e.what()) + " (in '" + path + "')");
  }
}

json to_metric_json(const MetricFileData& d) {
  validate_metric_data(d);
  auto vec = [](const Eigen::VectorXd& v) {
    json a = json::array();
    for (int i = 0; i < v.size(); ++i) a.push_back(v(i));
    return a;
  };
  json j;
  j["format"] = "ccmkit-metric";
  j["version"] = 1;
  j["system"] = {{"name", d.system_name}, {"nx", d.nx}, {"nu", d.nu}};
  json coefs = json::array();
  for (const auto& C : d.coefficients) {
    json m = json::array();
    for (int r = 0; r < C.rows(); ++r) m.push_back(vec(C.row(r).transpose()));
    coefs.push_back(m);
  }
  j["metric"] = {{"type", "dual_polynomial"}, {"depends_on", d.depends_on}, {"exponents", d.exponents}, {"coefficients", coefs}};
  if (d.rho)
    j["rho"] = {{"depends_on", d.rho->depends_on}, {"exponents", d.rho->exponents}, {"coefficients", d.rho->coefficients}};
  else
    j["rho"] = nullptr;
  j["lambda"] = d.lambda;
  j["eps"] = d.eps;
  j["w_lower"] = d.w_lower;
  j["w_upper"] = d.w_upper;
  j["region"] = {{"lower", vec(d.region_lower)}, {"upper", vec(d.region_upper)}};
  const auto& c = d.certificate;
  j["certificate"] = {{"points_checked", c.points_checked}, {"worst_margin", c.worst_margin},
                      {"worst_point", vec(c.worst_point)},   {"condition_number", c.condition_number},
                      {"date", c.date},                     {"command", c.command},
                      {"checker", c.checker}};
  return j;
}

void save_metric_file(const MetricFileData& data, const std::string& path) {
  const json j = to_metric_json(data);
  // Temporary file + rename (atomic_file.hpp): a killed `ccmkit synthesize` never leaves a truncated
  // metric file, and a failed write (OutputFileError) leaves a previous file at `path` untouched.
  write_file_atomically(path, j.dump(2) + "\n");
}

}  // namespace ccmkit::ccm
