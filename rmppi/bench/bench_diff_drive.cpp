// The differential-drive MPPI benchmark (docs/models.md sec. 4; examples/diff_drive/include/ccmkit/examples/diff_drive_benchmark.hpp):
// one CPU Mppi::optimize iteration (N rollouts x 100 steps, free energy, weights, sequence update)
// from the benchmark's start state, for N = 128, 2048, 8192, 16384 and 1 or 2 worker threads, in
// double (the CPU scalar). As in the published comparison (MPPI-Generic's and Nav2's timing loops),
// every iteration starts from the same state and warm-starts from the previous sequence.
// Arguments: (samples, threads).
#include <benchmark/benchmark.h>

#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/examples/diff_drive_benchmark.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

template <class S>
void BM_DiffDriveMppiOptimize(benchmark::State& st) {
  const DiffDriveBenchmark<S> bench;
  const int samples = static_cast<int>(st.range(0)), threads = static_cast<int>(st.range(1));
  Mppi<DiffDriveModel<S>, DiffDriveCost<S>> mppi(bench.model(), bench.cost(), bench.settings(samples, threads, 2409));
  const auto x0 = bench.start();
  for (auto _ : st) benchmark::DoNotOptimize(mppi.optimize(x0));
  st.counters["samples"] = samples;
  st.counters["threads"] = threads;
  st.SetItemsProcessed(st.iterations() * samples * DiffDriveBenchmark<S>::kHorizon);  // rollout steps
}
BENCHMARK_TEMPLATE(BM_DiffDriveMppiOptimize, double)
    ->ArgNames({"samples", "threads"})
    ->ArgsProduct({{128, 2048, 8192, 16384}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// One open-loop rollout of 100 steps (model, cost with map reads, noise, control cost), one thread.
template <class S>
void BM_DiffDriveRollout100(benchmark::State& st) {
  const DiffDriveBenchmark<S> bench;
  const auto c = detail::make_constants(bench.model(), bench.settings(1));
  std::vector<Vec<S, 2>> U(100, Vec<S, 2>(S(0.4), S(0.1)));
  const auto model = bench.model();
  const auto cost = bench.cost();
  const auto x0 = bench.start();
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(open_loop_rollout(model, cost, c, x0, U.data(), 100, n++, nullptr));
  st.SetItemsProcessed(st.iterations() * 100);
}
BENCHMARK_TEMPLATE(BM_DiffDriveRollout100, double);
BENCHMARK_TEMPLATE(BM_DiffDriveRollout100, float);

// The state cost alone (goal distance, heading, bilinear map read) at points along the diagonal.
template <class S>
void BM_DiffDriveStateCost(benchmark::State& st) {
  const DiffDriveBenchmark<S> bench;
  const auto cost = bench.cost();
  Vec<S, 3> x = bench.start();
  int k = 0;
  for (auto _ : st) {
    x(0) = x(1) = S(1) + S(0.001) * S(k++ % 9000);
    benchmark::DoNotOptimize(cost.running(x, 1));
  }
}
BENCHMARK_TEMPLATE(BM_DiffDriveStateCost, double);

}  // namespace

BENCHMARK_MAIN();
