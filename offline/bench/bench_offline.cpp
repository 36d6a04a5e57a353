// Offline synthesis benchmarks: dense certification throughput and Manchester-3 synthesis
// (NLP + exchange loop + certification) wall time.
//   build/offline/bench/bench_offline --benchmark_repetitions=5 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/metric_io.hpp"
#include "ccmkit/offline/presets.hpp"
#include "ccmkit/offline/synthesis.hpp"

using namespace ccmkit::offline;

static void BM_VerifyManchester3(benchmark::State& state) {
  const auto data = ccmkit::ccm::load_metric_file(std::string(CCMKIT_OFFLINE_METRICS_DIR) + "/manchester3.json");
  CertifySettings s;
  s.threads = static_cast<int>(state.range(0));
  long points = 0;
  for (auto _ : state) {
    const CertificateResult c = verify_metric(data, s);
    benchmark::DoNotOptimize(c.worst_margin);
    points = c.points_checked;
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["points_per_s"] = benchmark::Counter(static_cast<double>(points), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_VerifyManchester3)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Synthesis + certification, Manchester-3, degree 2, lambda 0.5, box |x_i| <= range(0).
static void BM_SynthesizeManchester3(benchmark::State& state) {
  const SystemModel model = system_model_by_name("manchester3");
  SynthesisSettings s = default_synthesis_settings("manchester3");
  s.lambda = 0.5;
  s.region_lower = Eigen::VectorXd::Constant(3, -static_cast<double>(state.range(0)));
  s.region_upper = -s.region_lower;
  s.verbosity = 0;
  double cond = 0;
  int solves = 0;
  for (auto _ : state) {
    const SynthesisResult r = synthesize(model, s);
    if (!r.certified) state.SkipWithError(r.message.c_str());
    cond = r.w_upper / r.w_lower;
    solves = r.nlp_solves;
  }
  state.counters["condition"] = cond;
  state.counters["nlp_solves"] = solves;
}
BENCHMARK(BM_SynthesizeManchester3)->Arg(2)->Arg(10)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(1);
BENCHMARK_MAIN();
