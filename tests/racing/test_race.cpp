// Smoke test of the race program's library function: one lap per controller with few samples
// writes the tables and the report, and bad settings throw naming the value.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

#include "ccmkit/racing/race.hpp"

using namespace ccmkit::racing;

TEST_CASE("run_racing: one short lap per controller writes CSV and the report", "[racing]") {
  RacingSettings s;
  s.laps = 1;
  s.speeds = {6.0};
  s.model = "analytic";  // no training in a unit test
  s.backend = "cpu";     // this test is the CPU back end's (the GPU's is run by hand: README)
  s.samples = 16;
  s.horizon = 20;
  s.candidate_samples = 2;
  s.threads = 1;
  s.max_time_factor = 3.0;
  s.plots = false;
  const std::filesystem::path out = std::filesystem::temp_directory_path() / "ccmkit_test_racing";
  std::filesystem::remove_all(out);
  const auto summary = run_racing(s, out);
  REQUIRE(summary.headlines.size() == 3);
  CHECK(std::filesystem::exists(out / "racing_report.md"));
  CHECK(std::filesystem::exists(out / "racing_summary.csv"));
  CHECK(std::filesystem::exists(out / "racing_laps.csv"));
  for (const char* c : {"mppi", "tube", "rmppi"}) CHECK(std::filesystem::exists(out / (std::string("racing_") + c + "_6.csv")));
  std::ifstream md(out / "racing_report.md");
  const std::string text((std::istreambuf_iterator<char>(md)), std::istreambuf_iterator<char>());
  CHECK(text.find("| RMPPI | 6 |") != std::string::npos);
  CHECK(text.find("Back end: CPU, 1 thread(s)") != std::string::npos);
  CHECK(text.find("Settings: 16 samples, horizon 20 steps") != std::string::npos);
  CHECK(summary.headlines[0].find("(CPU, 16 samples, horizon 20)") != std::string::npos);
  CHECK(summary.ok);  // every run finished its lap within the time limit
  std::filesystem::remove_all(out);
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
