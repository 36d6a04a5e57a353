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
