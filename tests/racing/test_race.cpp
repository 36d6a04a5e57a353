// The race program's library function: a small campaign (two seeds, one lap per controller, few
// samples) writes records, tables and the report, resumes and re-renders from its records; the
// record format and the table's statistics against independent computations; bad settings throw
// naming the value.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "ccmkit/racing/race.hpp"
#include "race_records.hpp"  // the program's record format and table (notebooks_cpp/racing/src)

using namespace ccmkit::racing;

namespace {
std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
// The report without its last paragraphs (which seeds this process raced, wall time, images).
std::string report_body(const std::string& md) { return md.substr(0, md.find("Seeds: ")); }

RacingSettings small_campaign() {
  RacingSettings s;
  s.seeds = 2;
  s.laps = 1;
  s.speeds = {6.0};
  s.model = "analytic";  // no training in a unit test
  s.backend = "cpu";     // this test is the CPU back end's (the GPU's is run by hand: README)
  s.samples = 16;
  s.horizon = 20;
  s.candidate_samples = 2;
  s.threads = 1;
  s.seed_threads = 2;
  s.max_time_factor = 3.0;
  s.plots = false;
  s.run.quiet = true;
  return s;
}
}  // namespace

TEST_CASE("run_racing: a two-seed campaign writes records, tables and the report; resume and --report-only reuse them", "[racing]") {
  RacingSettings s = small_campaign();
  const std::filesystem::path out = std::filesystem::temp_directory_path() / "ccmkit_test_racing";
  std::filesystem::remove_all(out);
  const auto summary = run_racing(s, out);
  REQUIRE(summary.headlines.size() == 3);
  for (const char* f : {"racing_report.md", "racing_table.csv", "racing_runs.csv", "racing_comparisons.csv"})
    CHECK(std::filesystem::exists(out / f));
  for (const char* c : {"mppi", "tube", "rmppi"}) CHECK(std::filesystem::exists(out / (std::string("racing_") + c + "_6.csv")));
  const std::string text = read_file(out / "racing_report.md");
  CHECK(text.find("| RMPPI | 6 | 2 |") != std::string::npos);  // two runs (seeds) per cell
  CHECK(text.find("Back end: CPU, 2 seed(s) in parallel x 1 thread(s)") != std::string::npos);
  CHECK(text.find("Settings: 16 samples, horizon 20 steps") != std::string::npos);
  CHECK(text.find("Campaign: seeds 0 to 1 (2)") != std::string::npos);
  CHECK(text.find("RMPPI vs MPPI") != std::string::npos);
  CHECK(text.find("(2 raced by this process, 0 read from") != std::string::npos);
  CHECK(summary.headlines[0].find("16 samples, horizon 20)") != std::string::npos);
  CHECK(summary.ok);  // every run finished its lap within the time limit

  // One more seed with --resume: the two recorded seeds are read back, one is raced.
  s.seeds = 3;
  s.run.resume = true;
  run_racing(s, out);
  const std::string resumed = read_file(out / "racing_report.md");
  CHECK(resumed.find("(1 raced by this process, 2 read from") != std::string::npos);
  CHECK(resumed.find("| RMPPI | 6 | 3 |") != std::string::npos);
  // --report-only re-renders the same report from the records (nothing raced).
  s.run.resume = false;
  s.report_only = true;
  run_racing(s, out);
  const std::string again = read_file(out / "racing_report.md");
  CHECK(again.find("(0 raced by this process, 3 read from") != std::string::npos);
  CHECK(report_body(again) == report_body(resumed));
  // Other settings do not match the records' fingerprint: an error, nothing re-rendered.
  s.samples = 32;
  CHECK_THROWS(run_racing(s, out));
  std::filesystem::remove_all(out);
}

TEST_CASE("run_racing: the scalar and batched executors race the same plant (both finish their laps)", "[racing]") {
  for (const char* executor : {"scalar", "simd"}) {
    if (std::string(executor) == "simd" && !racing_simd_available()) continue;
    RacingSettings s = small_campaign();
    s.seeds = 1;
    s.controllers = {"rmppi"};
    s.executor = executor;
    s.traces = false;
    const std::filesystem::path out = std::filesystem::temp_directory_path() / (std::string("ccmkit_test_racing_") + executor);
    std::filesystem::remove_all(out);
    const auto summary = run_racing(s, out);
    REQUIRE(summary.headlines.size() == 1);
    CHECK(summary.headlines[0].find(std::string("(") + executor + ",") != std::string::npos);
    CHECK(summary.ok);
    std::filesystem::remove_all(out);
  }
}

TEST_CASE("run_racing: bad settings throw naming the value", "[racing]") {
  RacingSettings s;
  s.controllers = {"mppi", "pid"};
  CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("'pid'"));
  s = RacingSettings{};
  s.speeds = {7.0, -1.0};
  CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("speed -1"));
  s = RacingSettings{};
  s.laps = 0;
  CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("laps = 0"));
  s = RacingSettings{};
  s.seeds = 0;
  CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("seeds = 0"));
  s = RacingSettings{};
  s.executor = "fpga";
  CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("executor 'fpga'"));
}

TEST_CASE("run_racing: sampler sizes default per back end; bad or unavailable back ends throw", "[racing]") {
  RacingSettings s;
  const SamplerSizes cpu = sampler_sizes(s, false), gpu = sampler_sizes(s, true);
  CHECK(cpu.samples == 64);
  CHECK(cpu.horizon == 40);
  CHECK(cpu.candidate_samples == 8);
  CHECK(cpu.alpha == 12000.0);
  CHECK(gpu.samples == 2048);
  CHECK(gpu.horizon == 100);  // the paper's 2 s at 50 Hz
  CHECK(gpu.candidate_samples == 64);
  CHECK(gpu.alpha == 30000.0);
  s.samples = 100;
  s.alpha = 5.0;
  CHECK(sampler_sizes(s, true).samples == 100);
  CHECK(sampler_sizes(s, false).samples == 100);
  CHECK(sampler_sizes(s, true).alpha == 5.0);
  CHECK(sampler_sizes(s, true).horizon == 100);
  s = RacingSettings{};
  CHECK(s.backend == "auto");
  s.backend = "tpu";
  CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("backend 'tpu'"));
  std::string why;
  if (!racing_gpu_available(&why)) {
    CHECK_FALSE(why.empty());
    CHECK(why.find("layouts") == std::string::npos);  // a CUDA build's host and nvcc layouts agree
    s.backend = "gpu";
    CHECK_THROWS_WITH(run_racing(s, "unused"), Catch::Contains("backend 'gpu' requested"));
  }
}

TEST_CASE("racing records: exact round trip, errors name the seed; the table's intervals and paired tests", "[racing]") {
  using namespace ccmkit::racing::detail;
  RunRecord a;
  a.timed_laps = 2;
  a.crashes_timed = 1;
  a.crashes = 2;
  a.finished = true;
  a.nominal_resets = 5;
  a.sim_time = 61.2345678901234;
  a.solve_ms_mean = 1.0 / 3.0;
  a.solve_ms_max = 7.25;
  a.speed_samples = 3000;
  a.speed_sum = 18000.123;
  a.speed_sq_sum = 1.1e5;
  a.top_speed = 7.5;
  a.max_slip = 0.3;
  a.lap_times = {30.1 / 3.0, 29.9};
  a.lap_crashes = {1, 0};
  const RunRecord b;  // no laps, not finished
  const std::string text = encode_seed({a, b});
  CHECK(text.find('\n') == std::string::npos);
  CHECK(text.find('\t') == std::string::npos);
  const auto back = decode_seed(text, 2, 7);
  REQUIRE(back.size() == 2);
  CHECK(back[0].lap_times == a.lap_times);  // bit for bit
  CHECK(back[0].lap_crashes == a.lap_crashes);
  CHECK(back[0].solve_ms_mean == a.solve_ms_mean);
  CHECK(back[0].sim_time == a.sim_time);
  CHECK(back[0].failed());
  CHECK(back[1].failed());  // unfinished
  CHECK(back[1].timed_laps == 0);
  CHECK_THROWS_WITH(decode_seed(text, 3, 7), Catch::Contains("seed 7"));
  CHECK_THROWS_WITH(decode_seed(text + " 1", 2, 7), Catch::Contains("too many"));

  // 10 seeds, MPPI fails on seeds 0-3, RMPPI on seed 0 only; one lap of 30 + seed seconds each.
  RacingSettings s;
  s.speeds = {7.0};
  s.controllers = {"mppi", "rmppi"};
  std::vector<std::vector<RunRecord>> records;
  for (int seed = 0; seed < 10; ++seed) {
    RunRecord r;
    r.timed_laps = 1;
    r.finished = true;
    r.lap_times = {30.0 + seed};
    r.lap_crashes = {0};
    RunRecord m = r, p = r;
    m.crashes_timed = seed < 4 ? 1 : 0;
    m.lap_crashes = {m.crashes_timed};
    p.crashes_timed = seed < 1 ? 1 : 0;
    p.lap_crashes = {p.crashes_timed};
    p.lap_times = {29.0 + seed};
    records.push_back({m, p});
  }
  const RaceTable t = tabulate(s, records, 0);
  REQUIRE(t.rows.size() == 2);
  CHECK(t.rows[0].failures == 4);
  // Wilson 95% of 4 / 10 by hand: centre (0.4 + z^2/20) / (1 + z^2/10), half-width
  // z sqrt(0.4 0.6 / 10 + z^2 / 400) / (1 + z^2/10), z = 1.96: 0.42776 -+ 0.25958 = [0.1682, 0.6873].
  CHECK(t.rows[0].failure_interval.lo == Approx(0.1682).margin(2e-4));
  CHECK(t.rows[0].failure_interval.hi == Approx(0.6873).margin(2e-4));
  CHECK(t.rows[0].lap_mean == Approx(34.5));
  CHECK(t.rows[0].clean_laps == 6);
  CHECK(t.rows[0].clean_lap_mean == Approx(36.5));  // seeds 4..9: 34 .. 39 s
  CHECK(t.rows[0].lap_interval.lo < 34.5);
  CHECK(t.rows[0].lap_interval.hi > 34.5);
  REQUIRE(t.comparisons.size() == 1);
  const ComparisonRow& c = t.comparisons[0];
  CHECK(c.a == "rmppi");
  CHECK(c.b == "mppi");
  CHECK(c.failures.only_a == 0);
  CHECK(c.failures.only_b == 3);
  CHECK(c.failures.p_value == Approx(0.25));  // exact McNemar: 2 * (1/2)^3
  CHECK(c.lap_difference == Approx(-1.0));
  CHECK(c.lap_difference_interval.lo == Approx(-1.0));  // every paired difference is -1
  CHECK(c.lap_difference_interval.hi == Approx(-1.0));
}
