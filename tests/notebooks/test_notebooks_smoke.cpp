// Smoke tests: each comparison program runs with tiny sizes, writes every file it promises, and
// every number in its CSV files is finite.
#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "contraction_validation/contraction_validation.hpp"
#include "controller_comparison/controller_comparison.hpp"
#include "free_energy_bound/free_energy_bound.hpp"
#include "ilqg_tracking/ilqg_tracking.hpp"
#include "output_checks.hpp"

namespace fs = std::filesystem;
using namespace ccmkit::notebooks;
using ccmkit::notebooks::test::check_csv_finite;
using ccmkit::notebooks::test::check_outputs;
using ccmkit::notebooks::test::fresh_dir;

TEST_CASE("ilqg_tracking runs small and writes finite outputs", "[notebooks]") {
  IlqgTrackingSettings s;
  s.horizon = 40;
  s.trials = 3;
  const auto dir = fresh_dir("ilqg");
  const auto summary = run_ilqg_tracking(s, dir);
  check_outputs(dir, summary, 3);
  s.trials = 0;
  CHECK_THROWS_WITH(run_ilqg_tracking(s, dir), Catch::Matchers::Contains("trials = 0"));
  fs::remove_all(dir);
}

TEST_CASE("contraction_validation runs small and writes finite outputs", "[notebooks]") {
  ContractionValidationSettings s;
  s.trials = 3;
  s.duration = 0.3;
  s.rate_fit_window = 0.2;
  const auto dir = fresh_dir("contraction");
  const auto summary = run_contraction_validation(s, dir);
  check_outputs(dir, summary, 9);  // 4 conditions x 2 systems + summary.csv
  s.offset = -1;
  CHECK_THROWS_WITH(run_contraction_validation(s, dir), Catch::Matchers::Contains("offset = -1"));
  s.offset = 0.4;
  s.manchester_metric = (dir / "missing.json").string();
  CHECK_THROWS(run_contraction_validation(s, dir));
  fs::remove_all(dir);
}

TEST_CASE("controller_comparison runs small and writes finite outputs", "[notebooks]") {
  ControllerComparisonSettings s;
  s.backend = "cpu";  // the CPU back end's test (test_notebooks_cuda runs the GPU's)
  s.seeds = 2;
  s.steps = 10;
  s.samples = 64;
  s.horizon = 20;
  s.candidate_samples = 8;
  s.m3_steps = 8;
  s.m3_samples = 16;
  s.m3_horizon = 8;
  s.m3_candidate_samples = 4;
  const auto dir = fresh_dir("comparison");
  const auto summary = run_controller_comparison(s, dir);
  // Circle: 3 free-energy traces, summary, candidate histogram; Manchester-3: 2 distance and
  // 2 free-energy traces, summary, candidate histogram.
  check_outputs(dir, summary, 13);  // and runs.csv (per seed), comparisons.csv (paired tests)
  for (const char* f : {"summary.csv", "candidates.csv", "candidates.png", "free_energy_robust.csv", "manchester3_summary.csv",
                        "manchester3_candidates.csv", "manchester3_candidates.png", "manchester3_distance_standard.csv",
                        "manchester3_distance_harder.png", "manchester3_free_energy_harder.csv"})
    CHECK(fs::exists(dir / f));
  // Four controllers x (3 circle settings, 2 Manchester-3 settings); 9 candidates x 6 RMPPI columns.
  CHECK(check_csv_finite(dir / "summary.csv") == 12);
  CHECK(check_csv_finite(dir / "manchester3_summary.csv") == 8);
  CHECK(check_csv_finite(dir / "candidates.csv") == 9);
  std::ifstream report(summary.report);
  const std::string text((std::istreambuf_iterator<char>(report)), std::istreambuf_iterator<char>());
  CHECK(text.find("RMPPI-CCM") != std::string::npos);
  CHECK(text.find("Failures per controller") != std::string::npos);
  fs::remove_all(dir);

  s.samples = 0;
  CHECK_THROWS_WITH(run_controller_comparison(s, dir), Catch::Matchers::Contains("samples"));
  s.samples = 64;
  s.m3_goal_radius = -1;
  CHECK_THROWS_WITH(run_controller_comparison(s, dir), Catch::Matchers::Contains("m3_goal_radius = -1"));
  s.m3_goal_radius = 1.5;
  s.manchester_metric = (dir / "missing.json").string();
  s.double_integrator = false;
  CHECK_THROWS(run_controller_comparison(s, dir));
  s.manchester_metric.clear();
  s.manchester = false;
  CHECK_THROWS_WITH(run_controller_comparison(s, dir), Catch::Matchers::Contains("at least one part"));
  fs::remove_all(dir);
}

TEST_CASE("free_energy_bound runs small and writes finite outputs", "[notebooks]") {
  FreeEnergyBoundSettings s;
  s.backend = "cpu";  // the CPU back end's test (test_notebooks_cuda runs the GPU's)
  s.steps = 4;
  s.samples = 16;
  s.horizon = 8;
  s.candidate_samples = 4;
  s.seeds = 2;  // the pooled summary and its intervals
  const auto dir = fresh_dir("free_energy");
  const auto summary = run_free_energy_bound(s, dir);
  check_outputs(dir, summary, 6);  // 4 cases, summary, terms
  const std::string report = ccmkit::notebooks::test::read_text(summary.report);
  for (const char* form : {"CCM Euclidean", "CCM metric", "iLQG empirical", "iLQG sampled", "Wilson", "applicable steps", "G_LR"})
    CHECK(report.find(form) != std::string::npos);
  s.seeds = 0;
  CHECK_THROWS_WITH(run_free_energy_bound(s, dir), Catch::Matchers::Contains("seeds = 0"));
  s.seeds = 1;
  s.steps = 1;
  CHECK_THROWS_WITH(run_free_energy_bound(s, dir), Catch::Matchers::Contains("steps = 1"));
  s.steps = 4;
  s.first_seed = -1;
  CHECK_THROWS_WITH(run_free_energy_bound(s, dir), Catch::Matchers::Contains("first_seed = -1"));
  fs::remove_all(dir);
}

TEST_CASE("free_energy_bound: seed index i runs with the seed value seed + i", "[notebooks][campaign]") {
  // A campaign's seed depends on its index alone: seed index 1 of base seed 1 is the run of base
  // seed 2's index 0 (every CSV and the report, which names the seed values 2..2, the same bytes),
  // and differs from index 0 of base seed 1.
  FreeEnergyBoundSettings s;
  s.backend = "cpu";
  s.steps = 4;
  s.samples = 16;
  s.horizon = 8;
  s.candidate_samples = 4;
  s.threads = 1;
  s.run.quiet = true;
  const auto run = [&](unsigned seed, long long first, const std::string& name) {
    s.seed = seed;
    s.first_seed = first;
    const auto dir = fresh_dir(name);
    run_free_energy_bound(s, dir);
    return dir;
  };
  const auto a = run(1, 1, "free_energy_index1"), b = run(2, 0, "free_energy_seed2"), c = run(1, 0, "free_energy_seed1");
  for (const char* f : {"summary.csv", "manchester3_ccm.csv", "manchester3_ilqg.csv", "double_integrator_ccm.csv",
                        "double_integrator_ilqg.csv", "report.md"}) {
    INFO(f);
    CHECK(ccmkit::notebooks::test::read_text(a / f) == ccmkit::notebooks::test::read_text(b / f));
  }
  CHECK(ccmkit::notebooks::test::read_text(a / "manchester3_ccm.csv") != ccmkit::notebooks::test::read_text(c / "manchester3_ccm.csv"));
  for (const auto& d : {a, b, c}) fs::remove_all(d);
}
