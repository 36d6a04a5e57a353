// The GPU back ends of controller_comparison and free_energy_bound (a GPU test: skipped with the
// reason when no CUDA device is present, tests/common/gpu_catch_main.cpp): tiny runs with
// backend = "gpu" write every file the programs promise, every number in their CSV files is finite,
// and the report and headlines name the GPU. PNGs are checked only where gnuplot runs (a GPU
// machine may not have it). The agreement of the GPU controllers with the CPU ones is
// test_rmppi_cuda's subject; here the programs' GPU paths (float copies of the set-ups, GPU
// iLQG gains on the RK4 Manchester-3 model, CCM feedback from the metric files, seeds on two host
// threads) run end to end.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>

#include "controller_comparison/controller_comparison.hpp"
#include "free_energy_bound/free_energy_bound.hpp"
#include "output_checks.hpp"

namespace fs = std::filesystem;
using namespace ccmkit::notebooks;
using ccmkit::notebooks::test::check_csv_finite;
using ccmkit::notebooks::test::check_outputs;
using ccmkit::notebooks::test::fresh_dir;
using ccmkit::notebooks::test::gnuplot_available;
using ccmkit::notebooks::test::read_text;

TEST_CASE("free_energy_bound runs on the GPU and writes finite outputs", "[notebooks][gpu]") {
  std::string why;
  REQUIRE(free_energy_bound_gpu_available(&why));  // the test main skips without a device
  FreeEnergyBoundSettings s;
  s.backend = "gpu";
  s.steps = 6;
  s.samples = 256;
  s.horizon = 12;
  s.candidate_samples = 16;
  const auto dir = fresh_dir("free_energy_gpu");
  const auto summary = run_free_energy_bound(s, dir);
  check_outputs(dir, summary, 6, gnuplot_available());  // 4 cases, summary, terms
  for (const char* f : {"manchester3_ccm.csv", "manchester3_ilqg.csv", "double_integrator_ccm.csv", "double_integrator_ilqg.csv"})
    CHECK(check_csv_finite(dir / f) == s.steps);
  CHECK(check_csv_finite(dir / "summary.csv") == 4);
  const std::string report = read_text(summary.report);
  CHECK_THAT(report, Catch::Contains("Back end: GPU, "));
  CHECK_THAT(report, Catch::Contains("chosen by backend = gpu"));
  CHECK_THAT(report, Catch::Contains("RMPPI (256 rollouts x 12 steps"));
  CHECK_THAT(summary.headlines.back(), Catch::Contains("back end: GPU"));
  fs::remove_all(dir);
}

TEST_CASE("controller_comparison runs on the GPU and writes finite outputs", "[notebooks][gpu]") {
  std::string why;
  REQUIRE(controller_comparison_gpu_available(&why));
  ControllerComparisonSettings s;
  s.backend = "gpu";
  s.seeds = 2;
  s.threads = 2;  // two host threads drive one GPU controller each
  s.steps = 10;
  s.samples = 256;
  s.horizon = 20;
  s.candidate_samples = 16;
  s.m3_steps = 8;
  s.m3_samples = 128;
  s.m3_horizon = 10;
  s.m3_candidate_samples = 8;
  const auto dir = fresh_dir("comparison_gpu");
  const auto summary = run_controller_comparison(s, dir);
  check_outputs(dir, summary, 11, gnuplot_available());  // as the CPU smoke test
  CHECK(check_csv_finite(dir / "summary.csv") == 12);
  CHECK(check_csv_finite(dir / "manchester3_summary.csv") == 8);
  CHECK(check_csv_finite(dir / "candidates.csv") == 9);
  for (const char* f : {"free_energy_standard.csv", "free_energy_robust.csv", "free_energy_robust_harder.csv",
                        "manchester3_distance_standard.csv", "manchester3_free_energy_harder.csv"})
    CHECK(check_csv_finite(dir / f) > 0);
  const std::string report = read_text(summary.report);
  CHECK_THAT(report, Catch::Contains("Back end: GPU, "));
  CHECK_THAT(report, Catch::Contains("chosen by backend = gpu"));
  CHECK_THAT(report, Catch::Contains("RMPPI-CCM"));
  CHECK_THAT(summary.headlines.back(), Catch::Contains("back end: GPU"));
  fs::remove_all(dir);
}
