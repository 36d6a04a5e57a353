// One RMPPI iteration with CCM feedback (min-norm law, published constant metric lambda = 0.8)
// on the planar double integrator: 1024 samples x 100 steps + 9 x 64 candidate samples, 2 threads.
// Every real-rollout step solves a geodesic (cold start), so this is far from real time on a CPU;
// real time with CCM is the GPU back end's job. Same settings as bench_rmppi.cpp otherwise.
#include <benchmark/benchmark.h>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/published_metrics.hpp"
#include "ccmkit/rmppi/controllers.hpp"
#include "circle_bench.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {
using namespace ccmkit::rmppi::bench;
using Ccm = ccm::CcmFeedback<DI, 1>;

Ccm make_ccm() { return Ccm(DI{}, ccm::published_double_integrator_metric(0.8)); }

void BM_RmppiIteration_Ccm(benchmark::State& st) {
  Rmppi<Model, CircleCost<double>, FixedFeedback<Ccm>> ctrl(circle_model(), robust_circle_cost(),
                                                           circle_settings(static_cast<int>(st.range(0))),
                                                           FixedFeedback<Ccm>{make_ccm()});
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(circle_start(k++)));
}
BENCHMARK(BM_RmppiIteration_Ccm)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

// One CCM feedback evaluation (cold-start geodesic) for scale.
void BM_CcmFeedbackCall(benchmark::State& st) {
  const Ccm fb = make_ccm();
  Vec<double, 4> x, xn;
  x << 2.0, 0.1, 0.2, 1.9;
  xn << 2.0, 0.0, 0.0, 2.0;
  for (auto _ : st) benchmark::DoNotOptimize(fb(0, x, xn, Vec<double, 2>::Zero()));
}
BENCHMARK(BM_CcmFeedbackCall);
}  // namespace

BENCHMARK_MAIN();
