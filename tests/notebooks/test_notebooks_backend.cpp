// The back-end choice of the comparison programs with a GPU back end (controller_comparison,
// free_energy_bound), without a GPU: the choice rules (choose_backend with given probes), the
// sampler sizes per back end (a size set in the settings wins), invalid names, "gpu" without a
// usable GPU throwing a clear std::runtime_error, and the report naming the back end and why.
// On a machine with a GPU the "no GPU" checks are skipped with a message (test_notebooks_cuda runs
// the GPU back end there).
#include <catch2/catch.hpp>

#include <filesystem>
#include <stdexcept>
#include <string>

#include "backend.hpp"
#include "controller_comparison/controller_comparison.hpp"
#include "free_energy_bound/free_energy_bound.hpp"
#include "output_checks.hpp"

namespace fs = std::filesystem;
using namespace ccmkit::notebooks;
using ccmkit::notebooks::test::fresh_dir;
using ccmkit::notebooks::test::read_text;

namespace {

GpuProbe probe(bool available) {
  GpuProbe p;
  p.built = true;
  p.available = available;
  if (available)
    p.device = "Test GPU (sm_90, 80 GiB)";
  else
    p.why = "no CUDA-capable device is detected";
  return p;
}

ControllerComparisonSettings tiny_comparison() {
  ControllerComparisonSettings s;
  s.seeds = 1;
  s.steps = 5;
  s.samples = 16;
  s.horizon = 8;
  s.candidate_samples = 4;
  s.m3_steps = 5;
  s.m3_samples = 16;
  s.m3_horizon = 8;
  s.m3_candidate_samples = 4;
  return s;
}

FreeEnergyBoundSettings tiny_bound() {
  FreeEnergyBoundSettings s;
  s.steps = 3;
  s.samples = 16;
  s.horizon = 8;
  s.candidate_samples = 4;
  return s;
}

}  // namespace

TEST_CASE("choose_backend: auto takes the GPU when one can be used, cpu and gpu force", "[notebooks][backend]") {
  const Backend a = choose_backend("prog", "auto", probe(true));
  CHECK(a.gpu);
  CHECK(a.device == "Test GPU (sm_90, 80 GiB)");
  CHECK(a.reason == "auto: a CUDA device is present");
  const Backend b = choose_backend("prog", "auto", probe(false));
  CHECK_FALSE(b.gpu);
  CHECK(b.reason == "auto: no GPU back end (no CUDA-capable device is detected)");
  CHECK_FALSE(choose_backend("prog", "auto", no_gpu_build()).gpu);
  CHECK_THAT(choose_backend("prog", "auto", no_gpu_build()).reason, Catch::Contains("this build has no CUDA back end"));
  const Backend c = choose_backend("prog", "cpu", probe(true));
  CHECK_FALSE(c.gpu);
  CHECK(c.reason == "backend = cpu");
  const Backend g = choose_backend("prog", "gpu", probe(true));
  CHECK(g.gpu);
  CHECK(g.reason == "backend = gpu");
  CHECK_THROWS_AS(choose_backend("prog", "gpu", probe(false)), std::runtime_error);
  CHECK_THROWS_WITH(choose_backend("prog", "gpu", probe(false)),
                    "prog: backend 'gpu' requested, but no CUDA-capable device is detected");
  CHECK_THROWS_WITH(choose_backend("prog", "gpu", no_gpu_build()), Catch::Contains("this build has no CUDA back end"));
  CHECK_THROWS_AS(choose_backend("prog", "tpu", probe(true)), std::invalid_argument);
  CHECK_THROWS_WITH(choose_backend("prog", "tpu", probe(true)), "prog: backend 'tpu', expected auto, cpu or gpu");
}

TEST_CASE("sampler sizes default per back end; sizes set in the settings win", "[notebooks][backend]") {
  ControllerComparisonSettings c;
  CHECK(c.backend == "auto");
  const ComparisonSizes cc = comparison_sizes(c, false), cg = comparison_sizes(c, true);
  CHECK(cc.samples == 256);
  CHECK(cc.horizon == 50);
  CHECK(cc.candidate_samples == 64);
  CHECK(cc.m3_samples == 256);
  CHECK(cc.m3_horizon == 30);
  CHECK(cc.m3_candidate_samples == 32);
  CHECK(cg.samples == 1024);  // the authors' circle test
  CHECK(cg.horizon == 50);
  CHECK(cg.candidate_samples == 64);
  CHECK(cg.m3_samples == 1024);
  CHECK(cg.m3_horizon == 30);
  CHECK(cg.m3_candidate_samples == 64);
  c.samples = 100;
  c.m3_candidate_samples = 7;
  CHECK(comparison_sizes(c, true).samples == 100);
  CHECK(comparison_sizes(c, false).samples == 100);
  CHECK(comparison_sizes(c, true).m3_candidate_samples == 7);
  CHECK(comparison_sizes(c, true).m3_samples == 1024);

  FreeEnergyBoundSettings f;
  CHECK(f.backend == "auto");
  const FreeEnergyBoundSizes fc = free_energy_bound_sizes(f, false), fg = free_energy_bound_sizes(f, true);
  CHECK(fc.samples == 256);
  CHECK(fc.horizon == 30);
  CHECK(fc.candidate_samples == 32);
  CHECK(fg.samples == 2048);
  CHECK(fg.horizon == 30);  // alpha is tuned for T = 30 (free_energy_bound.hpp)
  CHECK(fg.candidate_samples == 128);
  f.horizon = 12;
  CHECK(free_energy_bound_sizes(f, true).horizon == 12);
  CHECK(free_energy_bound_sizes(f, false).horizon == 12);
  CHECK(free_energy_bound_sizes(f, true).samples == 2048);
}

TEST_CASE("an unknown backend name is refused", "[notebooks][backend]") {
  auto c = tiny_comparison();
  c.backend = "tpu";
  CHECK_THROWS_WITH(run_controller_comparison(c, fresh_dir("backend_cc")), Catch::Contains("backend 'tpu'"));
  auto f = tiny_bound();
  f.backend = "tpu";
  CHECK_THROWS_WITH(run_free_energy_bound(f, fresh_dir("backend_feb")), Catch::Contains("backend 'tpu'"));
}

TEST_CASE("backend gpu without a usable GPU throws a clear error; auto runs on the CPU and says why", "[notebooks][backend]") {
  std::string why_cc, why_feb;
  const bool gpu_cc = controller_comparison_gpu_available(&why_cc);
  const bool gpu_feb = free_energy_bound_gpu_available(&why_feb);
  CHECK(gpu_cc == gpu_feb);  // one build, one machine
  if (gpu_cc) {
    WARN("a GPU can be used here: the no-GPU checks are skipped (test_notebooks_cuda runs the GPU back end)");
    return;
  }
  CHECK_FALSE(why_cc.empty());
  CHECK_FALSE(why_feb.empty());
  const auto dir_cc = fresh_dir("backend_cc"), dir_feb = fresh_dir("backend_feb");
  auto c = tiny_comparison();
  c.backend = "gpu";
  CHECK_THROWS_AS(run_controller_comparison(c, dir_cc), std::runtime_error);
  CHECK_THROWS_WITH(run_controller_comparison(c, dir_cc),
                    "controller_comparison: backend 'gpu' requested, but " + why_cc);
  CHECK_FALSE(fs::exists(dir_cc));  // refused before writing anything
  auto f = tiny_bound();
  f.backend = "gpu";
  CHECK_THROWS_AS(run_free_energy_bound(f, dir_feb), std::runtime_error);
  CHECK_THROWS_WITH(run_free_energy_bound(f, dir_feb), "free_energy_bound: backend 'gpu' requested, but " + why_feb);
  CHECK_FALSE(fs::exists(dir_feb));

  // auto: the CPU, and the report and headlines say so and why.
  c.backend = "auto";
  const auto sc = run_controller_comparison(c, dir_cc);
  CHECK(sc.ok);
  const std::string rc = read_text(sc.report);
  CHECK_THAT(rc, Catch::Contains("Back end: CPU"));
  CHECK_THAT(rc, Catch::Contains("auto: no GPU back end (" + why_cc + ")"));
  CHECK_THAT(sc.headlines.back(), Catch::Contains("back end: CPU"));
  f.backend = "auto";
  const auto sf = run_free_energy_bound(f, dir_feb);
  CHECK(sf.ok);
  const std::string rf = read_text(sf.report);
  CHECK_THAT(rf, Catch::Contains("Back end: CPU"));
  CHECK_THAT(rf, Catch::Contains("auto: no GPU back end (" + why_feb + ")"));
  CHECK_THAT(rf, Catch::Contains("RMPPI (16 rollouts x 8 steps"));
  fs::remove_all(dir_cc);
  fs::remove_all(dir_feb);
}

TEST_CASE("backend cpu is named in the report", "[notebooks][backend]") {
  const auto dir = fresh_dir("backend_cpu");
  auto f = tiny_bound();
  f.backend = "cpu";
  const auto s = run_free_energy_bound(f, dir);
  CHECK(s.ok);
#if defined(CCMKIT_HAVE_XSIMD)
  CHECK(f.executor == "simd");  // the default CPU executor where the build has xsimd
  CHECK_THAT(read_text(s.report), Catch::Contains("Back end: CPU, batched SIMD executor (rmppi::BatchedRmppi in float"));
#endif
  CHECK_THAT(read_text(s.report), Catch::Contains("2 thread(s)); chosen by backend = cpu"));
  fs::remove_all(dir);
  // The reference executor on request.
  f.executor = "scalar";
  const auto s2 = run_free_energy_bound(f, dir);
  CHECK(s2.ok);
  CHECK_THAT(read_text(s2.report), Catch::Contains("Back end: CPU, scalar executor (rmppi::Rmppi in double, 2 thread(s)); chosen by backend = cpu"));
  fs::remove_all(dir);
  // An unknown executor is refused by name.
  f.executor = "vector";
  CHECK_THROWS_WITH(run_free_energy_bound(f, dir), Catch::Contains("executor = 'vector'; expected simd or scalar"));
}
