// Fault injection on the metric-file reader, position by position, over the committed metric files:
//   - every proper prefix (a file truncated at every byte) is refused with MetricFileError;
//   - every field replaced by a value of the wrong type, and every object key removed (except the
//     optional "rho"), is refused with MetricFileError whose message names the field's path;
//   - every byte overwritten with a character that breaks the JSON syntax is refused.
// Nothing may crash, hang or be silently accepted (the file loader is also fuzzed: fuzz/).
#include <catch2/catch.hpp>

#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "ccmkit/ccm/metric_file.hpp"

using namespace ccmkit;
using nlohmann::json;

namespace {

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

const char* kFiles[] = {"double_integrator.json", "manchester3.json", "pvtol.json"};

std::string metric_path(const char* name) { return std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/" + name; }

/// Visits every value of j with its path in the reader's notation ("metric.coefficients[0][1]").
void visit(json& j, const std::string& path, const std::function<void(json&, const std::string&)>& f) {
  f(j, path);
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) visit(it.value(), path.empty() ? it.key() : path + "." + it.key(), f);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i) visit(j[i], path + "[" + std::to_string(i) + "]", f);
  }
}

/// A value of another JSON type than v.
json wrong_type(const json& v) {
  if (v.is_string()) return 7;
  if (v.is_number()) return "7";
  if (v.is_array()) return json::object();
  if (v.is_object()) return json::array();
  return 1.5;  // null (rho absent) or bool
}

/// The first object path component the reader names for `path` ("metric.coefficients" for
/// "metric.coefficients[0][1]", "(root)" for the root).
std::string field_prefix(const std::string& path) {
  if (path.empty()) return "(root)";
  const auto b = path.find('[');
  return b == std::string::npos ? path : path.substr(0, b);
}

}  // namespace

TEST_CASE("metric file truncated at every position is refused", "[ccm][metric_file][faults]") {
  for (const char* name : kFiles) {
    const std::string full = slurp(metric_path(name));
    REQUIRE(full.size() > 100);
    REQUIRE_NOTHROW(ccm::parse_metric_string(full));
    const std::size_t end = full.find_last_of('}');  // every shorter prefix is incomplete
    int refused = 0;
    for (std::size_t len = 0; len <= end; ++len) {
      try {
        ccm::parse_metric_string(full.substr(0, len));
        FAIL_CHECK(name << ": the prefix of " << len << " bytes was accepted");
      } catch (const ccm::MetricFileError&) {
        ++refused;
      }
    }
    CHECK(refused == int(end) + 1);
  }
}

TEST_CASE("metric file with a wrong field at every position is refused naming the field", "[ccm][metric_file][faults]") {
  for (const char* name : kFiles) {
    const json original = json::parse(slurp(metric_path(name)));
    // Collect the paths first (visiting while editing a copy).
    std::vector<std::string> paths;
    json scan = original;
    visit(scan, "", [&](json&, const std::string& p) { paths.push_back(p); });
    int checked = 0;
    for (const std::string& target : paths) {
      json edited = original;
      visit(edited, "", [&](json& v, const std::string& p) {
        if (p == target) v = wrong_type(v);
      });
      INFO(name << ": " << target << " replaced by " << edited.dump().substr(0, 0));
      try {
        ccm::parse_metric_json(edited);
        FAIL_CHECK(name << ": a wrong type at '" << target << "' was accepted");
      } catch (const ccm::MetricFileError& e) {
        const std::string msg = e.what();
        CHECK_THAT(msg, Catch::Contains(field_prefix(target)));
        ++checked;
      }
    }
    CHECK(checked == int(paths.size()));
    // Every key removed (rho is optional: its removal is accepted and means "no rho").
    int removed = 0;
    for (const std::string& target : paths) {
      const auto dot = target.find_last_of('.');
      if (target.empty() || target.back() == ']') continue;
      const std::string parent = dot == std::string::npos ? "" : target.substr(0, dot);
      const std::string key = dot == std::string::npos ? target : target.substr(dot + 1);
      json edited = original;
      visit(edited, "", [&](json& v, const std::string& p) {
        if (p == parent && v.is_object()) v.erase(key);
      });
      INFO(name << ": key " << target << " removed");
      if (target == "rho" || target == "system.fingerprint" || target == "certificate.digest") {  // optional (older files have none)
        CHECK_NOTHROW(ccm::parse_metric_json(edited));
        continue;
      }
      CHECK_THROWS_AS(ccm::parse_metric_json(edited), ccm::MetricFileError);
      ++removed;
    }
    CHECK(removed > 10);
  }
}

TEST_CASE("metric file with a syntax-breaking byte at every position is refused", "[ccm][metric_file][faults]") {
  const std::string full = slurp(metric_path("manchester3.json"));
  // '\x01' is never valid in JSON outside strings, and a raw control character is invalid inside
  // strings too: every position must give MetricFileError.
  for (std::size_t i = 0; i < full.size(); ++i) {
    std::string s = full;
    s[i] = '\x01';
    CHECK_THROWS_AS(ccm::parse_metric_string(s), ccm::MetricFileError);
  }
  CHECK_THROWS_AS(ccm::load_metric_file("/nonexistent/metric.json"), ccm::MetricFileError);
}

TEST_CASE("metric file regressions found by fuzz_metric_file", "[ccm][metric_file][faults]") {
  // A number too large for a double: nlohmann::json throws out_of_range (not parse_error), which
  // escaped the reader as a foreign exception type (the CLI reported an internal error, exit 1).
  std::string text = slurp(metric_path("manchester3.json"));
  const auto pos = text.find("\"points_checked\": ");
  REQUIRE(pos != std::string::npos);
  text.insert(pos + std::string("\"points_checked\": ").size(), "947241587398e67793669");
  CHECK_THROWS_AS(ccm::parse_metric_string(text), ccm::MetricFileError);
  CHECK_THROWS_AS(ccm::parse_metric_string("[1e999]"), ccm::MetricFileError);
}
