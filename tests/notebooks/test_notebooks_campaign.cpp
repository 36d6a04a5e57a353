// The campaign library (seed ranges, parts, record files, resume, merge) and the statistics of the
// campaign reports, against closed forms.
#include <atomic>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "campaign.hpp"
#include "report.hpp"
#include "spec_file.hpp"
#include "statistics.hpp"

namespace fs = std::filesystem;
using namespace ccmkit::notebooks;

namespace {
fs::path fresh_dir(const std::string& name) {
  const auto d = fs::temp_directory_path() / ("ccmkit_campaign_test_" + name);
  fs::remove_all(d);
  return d;
}
double binomial_half_cdf(int k, int n) {  // P(X <= k), X ~ Binomial(n, 1/2), by exact integer sums
  double sum = 0, c = 1;
  for (int i = 0; i <= k; ++i) {
    sum += c;
    c = c * (n - i) / (i + 1);
  }
  return sum / std::pow(2.0, n);
}
}  // namespace

TEST_CASE("wilson_interval matches known values", "[statistics]") {
  auto w = wilson_interval(0, 20);
  CHECK(w.lo == 0.0);
  CHECK(w.hi == Approx(0.16113).margin(5e-5));
  w = wilson_interval(10, 20);
  CHECK(w.lo == Approx(0.29929).margin(5e-5));
  CHECK(w.hi == Approx(0.70071).margin(5e-5));
  w = wilson_interval(3, 10);
  CHECK(w.lo == Approx(0.10779).margin(5e-5));
  CHECK(w.hi == Approx(0.60322).margin(5e-5));
  w = wilson_interval(20, 20);
  CHECK(w.lo == Approx(0.83887).margin(5e-5));
  CHECK(w.hi == 1.0);
  // Symmetry k <-> n - k, and the interval contains the estimate and narrows with n.
  for (int k = 0; k <= 50; ++k) {
    const auto a = wilson_interval(k, 50), b = wilson_interval(50 - k, 50);
    CHECK(a.lo == Approx(1 - b.hi).margin(1e-12));
    CHECK(a.lo <= k / 50.0);
    CHECK(a.hi >= k / 50.0);
  }
  CHECK(wilson_interval(50, 500).hi - wilson_interval(50, 500).lo < wilson_interval(5, 50).hi - wilson_interval(5, 50).lo);
  // z = 1: the 68% interval of 10/20 is 0.5 +- sqrt(0.25/20 + 1/1600) / (1 + 1/20).
  CHECK(wilson_interval(10, 20, 1.0).hi == Approx(0.5 + std::sqrt(0.25 / 20 + 1.0 / 1600) / 1.05).epsilon(1e-12));
  CHECK_THROWS_WITH(wilson_interval(3, 0), Catch::Matchers::Contains("n = 0"));
  CHECK_THROWS_WITH(wilson_interval(21, 20), Catch::Matchers::Contains("successes = 21"));
  CHECK_THROWS(wilson_interval(1, 20, 0.0));
}

TEST_CASE("mcnemar_exact_p is the two-sided binomial test on the discordant pairs", "[statistics]") {
  CHECK(mcnemar_exact_p(0, 5) == Approx(2.0 / 32));
  CHECK(mcnemar_exact_p(1, 9) == Approx(22.0 / 1024));
  CHECK(mcnemar_exact_p(8, 2) == Approx(112.0 / 1024));
  CHECK(mcnemar_exact_p(5, 5) == 1.0);
  CHECK(mcnemar_exact_p(0, 0) == 1.0);
  for (int n = 1; n <= 60; n += 7)
    for (int b = 0; b <= n; b += 3) {
      const double expected = std::min(1.0, 2 * binomial_half_cdf(std::min(b, n - b), n));
      CHECK(mcnemar_exact_p(b, n - b) == Approx(expected).epsilon(1e-10));
      CHECK(mcnemar_exact_p(b, n - b) == mcnemar_exact_p(n - b, b));
    }
  CHECK(mcnemar_exact_p(400, 600) < 1e-9);  // large n in log space stays finite
  CHECK(mcnemar_exact_p(400, 600) > 0);
  CHECK_THROWS(mcnemar_exact_p(-1, 3));
}

TEST_CASE("bootstrap intervals: deterministic, exact for constants, close to the normal interval", "[statistics]") {
  const std::vector<double> c(30, 2.5);
  const auto ic = bootstrap_mean_interval(c);
  CHECK(ic.lo == 2.5);
  CHECK(ic.hi == 2.5);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> g(3.0, 2.0);
  std::vector<double> v(400);
  for (auto& x : v) x = g(rng);
  const double n = double(v.size());
  double mean = 0, var = 0;
  for (double x : v) mean += x / n;
  for (double x : v) var += (x - mean) * (x - mean) / (n - 1);
  const double half = 1.96 * std::sqrt(var / n);
  const auto a = bootstrap_mean_interval(v, 4000, 9), b = bootstrap_mean_interval(v, 4000, 9);
  CHECK(a.lo == b.lo);
  CHECK(a.hi == b.hi);
  CHECK(a.lo == Approx(mean - half).margin(0.15 * half));
  CHECK(a.hi == Approx(mean + half).margin(0.15 * half));
  // Paired: a shift by 1 plus noise common to both has the difference interval [1, 1].
  std::vector<double> shifted = v;
  for (auto& x : shifted) x += 1.0;
  const auto d = paired_bootstrap_mean_difference(shifted, v);
  CHECK(d.lo == Approx(1.0).margin(1e-12));
  CHECK(d.hi == Approx(1.0).margin(1e-12));
  CHECK_THROWS(bootstrap_mean_interval({}));
  CHECK_THROWS(paired_bootstrap_mean_difference({1.0}, {1.0, 2.0}));
  CHECK_THROWS_WITH(bootstrap_mean_interval({1.0, std::nan("")}), Catch::Matchers::Contains("non-finite"));
}

TEST_CASE("paired_failure_comparison counts the discordant seeds", "[statistics]") {
  // 10 seeds: A fails on 0-5, B on 4-6: only A 0-3 (4), only B 6 (1), both 4-5.
  std::vector<bool> a(10, false), b(10, false);
  for (int i = 0; i <= 5; ++i) a[i] = true;
  for (int i = 4; i <= 6; ++i) b[i] = true;
  const auto c = paired_failure_comparison(a, b);
  CHECK(c.seeds == 10);
  CHECK(c.failures_a == 6);
  CHECK(c.failures_b == 3);
  CHECK(c.only_a == 4);
  CHECK(c.only_b == 1);
  CHECK(c.difference == Approx(0.3));
  CHECK(c.p_value == Approx(mcnemar_exact_p(4, 1)));
  CHECK(c.p_value == Approx(12.0 / 32));
  CHECK(c.difference_interval.lo <= 0.3);
  CHECK(c.difference_interval.hi >= 0.3);
  CHECK(c.difference_interval.lo >= -1.0);
  CHECK(c.difference_interval.hi <= 1.0);
  // Identical controllers: no discordant seed, p = 1, the difference interval is [0, 0].
  const auto same = paired_failure_comparison(a, a);
  CHECK(same.p_value == 1.0);
  CHECK(same.difference_interval.lo == 0.0);
  CHECK(same.difference_interval.hi == 0.0);
}

TEST_CASE("seed ranges, shards and parts", "[campaign]") {
  const auto r = campaign::parse_seed_range("5:12");
  CHECK(r.begin == 5);
  CHECK(r.end == 12);
  CHECK_THROWS_WITH(campaign::parse_seed_range("12:5"), Catch::Matchers::Contains("12:5"));
  CHECK_THROWS(campaign::parse_seed_range("5"));
  CHECK_THROWS(campaign::parse_seed_range("a:3"));
  const auto s = campaign::parse_shard("2/3");
  CHECK(s.index == 2);
  CHECK(s.count == 3);
  CHECK_THROWS_WITH(campaign::parse_shard("3/3"), Catch::Matchers::Contains("3/3"));
  CHECK_THROWS(campaign::parse_shard("1-3"));
  std::set<long long> all;
  std::size_t total = 0;
  for (int p = 0; p < 3; ++p)
    for (long long seed : campaign::seeds_of_part(r, p, 3)) {
      CHECK((seed - r.begin) % 3 == p);
      all.insert(seed);
      ++total;
    }
  CHECK(total == 7);
  CHECK(all.size() == 7);
  CHECK(*all.begin() == 5);
  CHECK(*all.rbegin() == 11);
  for (double x : {0.1, 1.0 / 3.0, -2.5e-300, 6.02214076e23, std::nextafter(1.0, 2.0)})
    CHECK(campaign::parse_double(campaign::exact(x)) == x);
  CHECK(std::isnan(campaign::parse_double(campaign::exact(std::nan("")))));
  CHECK_THROWS(campaign::parse_double("1.5x"));
}

TEST_CASE("run_campaign records every seed, resumes, ignores a truncated last line, merges shards", "[campaign]") {
  const auto dir = fresh_dir("run");
  std::atomic<int> calls{0};
  const auto work = [&](long long seed) {
    ++calls;
    return "value " + std::to_string(seed * seed);
  };
  campaign::CampaignSettings cs;
  cs.seeds = {2, 12};
  cs.threads = 3;
  cs.control.quiet = true;
  auto r = campaign::run_campaign(cs, dir, "test", "settings A", work);
  CHECK(r.writes_outputs);
  CHECK(calls == 10);
  REQUIRE(r.records.size() == 10);
  for (std::size_t i = 0; i < 10; ++i) {
    CHECK(r.records[i].seed == long(i) + 2);
    CHECK(r.records[i].text == "value " + std::to_string((i + 2) * (i + 2)));
  }
  // Resume after a kill: drop the last 4 records, leave a truncated line; 4 seeds are run again.
  const auto file = dir / "rank0-of-1.records";
  {
    std::ifstream in(file);
    std::string content, line;
    for (int i = 0; i < 7 && std::getline(in, line); ++i) content += line + "\n";  // header + 6 records
    std::ofstream out(file, std::ios::trunc);
    out << content << "11\tvalue 1";  // no newline: a write in flight
  }
  calls = 0;
  cs.control.resume = true;
  r = campaign::run_campaign(cs, dir, "test", "settings A", work);
  CHECK(calls == 4);
  CHECK(r.reused == 6);
  REQUIRE(r.records.size() == 10);
  CHECK(r.records.back().text == "value 121");
  CHECK(campaign::read_records(dir, "test", "settings A").size() == 10);  // the truncated line was cut off
  // Other settings: refused, naming the file.
  CHECK_THROWS_WITH(campaign::run_campaign(cs, dir, "test", "settings B", work), Catch::Matchers::Contains("rank0-of-1.records"));
  // A corrupt complete line is an error, not a silently wrong result.
  {
    std::ofstream out(file, std::ios::app);
    out << "3\tvalue 10\t0123456789abcdef\n";
  }
  CHECK_THROWS_WITH(campaign::read_records(dir, "test", "settings A"), Catch::Matchers::Contains("corrupt"));

  // Job array: shard 1/2, a merge that finds seeds missing, shard 0/2, the merge.
  const auto sdir = fresh_dir("shards");
  campaign::CampaignSettings sh = cs;
  sh.control.resume = false;
  sh.control.shard = campaign::Shard{1, 2};
  calls = 0;
  r = campaign::run_campaign(sh, sdir, "test", "settings A", work);
  CHECK_FALSE(r.writes_outputs);
  CHECK(calls == 5);
  campaign::CampaignSettings merge = cs;
  merge.control.resume = false;
  merge.control.merge = true;
  CHECK_THROWS_WITH(campaign::run_campaign(merge, sdir, "test", "settings A", work), Catch::Matchers::Contains("no record"));
  sh.control.shard = campaign::Shard{0, 2};
  campaign::run_campaign(sh, sdir, "test", "settings A", work);
  calls = 0;
  r = campaign::run_campaign(merge, sdir, "test", "settings A", work);
  CHECK(calls == 0);
  REQUIRE(r.records.size() == 10);
  for (std::size_t i = 0; i < 10; ++i) CHECK(r.records[i].text == "value " + std::to_string((i + 2) * (i + 2)));
  // An exception in the work is rethrown.
  cs.control.resume = false;
  CHECK_THROWS_WITH(campaign::run_campaign(cs, dir, "test", "settings A",
                                           [](long long seed) -> std::string {
                                             if (seed == 7) throw std::runtime_error("seed 7 broke");
                                             return "x";
                                           }),
                    Catch::Matchers::Contains("seed 7 broke"));
  fs::remove_all(dir);
  fs::remove_all(sdir);
}

TEST_CASE("ResultsTable: typed columns, checked rows, exact reals, quoted text", "[campaign]") {
  using T = ResultsTable::Type;
  ResultsTable t({{"name", T::kText}, {"count", T::kInteger}, {"value", T::kReal}});
  t.add_row({std::string("a"), 3LL, 0.1});
  t.add_row({std::string("b, \"quoted\""), -2LL, 1.0 / 3.0});
  CHECK_THROWS_WITH(t.add_row({std::string("c"), 1.5, 0.0}), Catch::Contains("'count'"));
  CHECK_THROWS_WITH(t.add_row({std::string("c"), 1LL}), Catch::Contains("got 2 values, expected 3"));
  CHECK(t.rows() == 2);
  CHECK(t.integer(0, "count") == 3);
  CHECK(t.text(1, "name") == "b, \"quoted\"");
  CHECK_THROWS_WITH(t.real(0, "count"), Catch::Contains("another type"));
  CHECK_THROWS_WITH(t.real(0, "missing"), Catch::Contains("no column 'missing'"));
  // %.17g gives the same double back; the text with a comma and quotes is quoted, quotes doubled.
  CHECK(t.csv() == "name,count,value\na,3,0.10000000000000001\n\"b, \"\"quoted\"\"\",-2,0.33333333333333331\n");
  CHECK(std::strtod("0.33333333333333331", nullptr) == 1.0 / 3.0);
}

namespace {
struct ToySpec {
  int n = 0;
  unsigned seed = 0;
  long long first = 0;
  bool flag = false;
  double x = 0;
  std::string name;
  std::vector<double> v;
  std::vector<std::string> names;
  std::optional<int> maybe;
};
template <class S, class V>
void visit_toy(S& s, V&& v) {
  v("n", s.n), v("seed", s.seed), v("first", s.first), v("flag", s.flag), v("x", s.x), v("name", s.name), v("v", s.v);
  v("names", s.names), v("maybe", s.maybe);
}
}  // namespace

TEST_CASE("spec files: every field written and read back exactly; missing, unknown and bad keys named", "[campaign]") {
  ToySpec a{-3, 4000000000u, -7, true, 0.1 + 0.2, "with spaces", {1.0 / 3.0, -0.0, 1e300}, {"a b", "", "c"}, 5};
  const std::string text = spec::text_of(a, [](const ToySpec& s, auto& w) { visit_toy(s, w); });
  ToySpec b;
  spec::SpecReader r(text, "toy");
  visit_toy(b, r);
  r.finish();
  CHECK(b.n == a.n);
  CHECK(b.seed == a.seed);
  CHECK(b.first == a.first);
  CHECK(b.flag);
  CHECK(b.x == a.x);  // exact
  CHECK(b.name == a.name);
  CHECK(b.v == a.v);
  CHECK(std::signbit(b.v[1]));
  CHECK(b.names == a.names);
  CHECK(b.maybe == 5);
  a.maybe.reset();
  ToySpec c;
  spec::SpecReader r2(spec::text_of(a, [](const ToySpec& s, auto& w) { visit_toy(s, w); }), "toy");
  visit_toy(c, r2);
  CHECK(!c.maybe);
  // A missing key, a key the spec does not know, a value that does not parse.
  ToySpec d;
  spec::SpecReader missing("n 1\n", "toy.txt");
  CHECK_THROWS_WITH(visit_toy(d, missing), Catch::Contains("toy.txt: key 'seed': no such key"));
  spec::SpecReader extra(text + "other 1\n", "toy.txt");
  visit_toy(d, extra);
  CHECK_THROWS_WITH(extra.finish(), Catch::Contains("key 'other': a key this program does not know"));
  std::string bad = text;
  bad.replace(bad.find("x "), bad.find('\n', bad.find("x ")) - bad.find("x "), "x 1.5abc");
  spec::SpecReader bad_reader(bad, "toy.txt");
  CHECK_THROWS_WITH(visit_toy(d, bad_reader), Catch::Contains("key 'x': '1.5abc' is not a number"));
  CHECK_THROWS_WITH(spec::SpecReader::from_file("/nonexistent/spec.txt"), Catch::Contains("/nonexistent/spec.txt"));
}
