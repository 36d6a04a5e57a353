// One controller iteration on the planar double integrator (circle task, robust cost):
//  - RMPPI: 1024 samples x 100 steps (AIS) + 9 x 64 candidate samples (NSP), iLQG gains recomputed
//    along the nominal each step; threads as the argument.
//  - MPPI and Tube-MPPI with the same sample count, for reference.
//  - The sampling core alone (rollout steps per second).
// The problem (model, settings, cost, real states) is circle_bench.hpp's.
#include <benchmark/benchmark.h>

#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/rmppi.hpp"
#include "circle_bench.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {
using namespace ccmkit::rmppi::bench;
using Ilqg = IlqgTrackingFeedback<Model>;

Ilqg ilqg_feedback() {
  Ilqg fb;
  fb.model = circle_model();
  fb.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  fb.R = 0.2 * Mat<double, 2, 2>::Identity();
  fb.Qf = fb.Q;
  return fb;
}

void BM_RmppiIteration_Ilqg(benchmark::State& st) {
  Rmppi<Model, CircleCost<double>, Ilqg> ctrl(circle_model(), robust_circle_cost(), circle_settings(static_cast<int>(st.range(0))), ilqg_feedback());
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(circle_start(k++)));
}
BENCHMARK(BM_RmppiIteration_Ilqg)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TubeMppiIteration_Ilqg(benchmark::State& st) {
  TubeMppi<Model, CircleCost<double>, Ilqg> ctrl(circle_model(), robust_circle_cost(), circle_settings(static_cast<int>(st.range(0))), ilqg_feedback());
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(circle_start(k++)));
}
BENCHMARK(BM_TubeMppiIteration_Ilqg)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MppiIteration(benchmark::State& st) {
  Mppi<Model, CircleCost<double>> ctrl(circle_model(), robust_circle_cost(), circle_settings(static_cast<int>(st.range(0))));
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(circle_start(k++)));
}
BENCHMARK(BM_MppiIteration)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Single-threaded sampling core: one augmented rollout of 100 steps with a gain schedule.
void BM_AugmentedRollout100(benchmark::State& st) {
  const Model m = circle_model();
  const auto c = detail::make_constants(m, circle_settings(1));
  std::vector<Vec<double, 2>> U(100, Vec<double, 2>::Zero());
  Ilqg fb = ilqg_feedback();
  std::vector<State> xs(101, circle_start(0));
  for (int t = 0; t < 100; ++t) xs[static_cast<std::size_t>(t + 1)] = m.step(xs[static_cast<std::size_t>(t)], U[static_cast<std::size_t>(t)]);
  fb.update(xs.data(), U.data(), 100);
  const auto view = fb.feedback();
  const auto cost = robust_circle_cost();
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(augmented_rollout(m, cost, view, c, circle_start(1), circle_start(0), U.data(), 100, n++, nullptr));
  st.SetItemsProcessed(st.iterations() * 100);
}
BENCHMARK(BM_AugmentedRollout100);

void BM_OpenLoopRollout100(benchmark::State& st) {
  const Model m = circle_model();
  const auto c = detail::make_constants(m, circle_settings(1));
  std::vector<Vec<double, 2>> U(100, Vec<double, 2>::Zero());
  const auto cost = robust_circle_cost();
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(open_loop_rollout(m, cost, c, circle_start(0), U.data(), 100, n++, nullptr));
  st.SetItemsProcessed(st.iterations() * 100);
}
BENCHMARK(BM_OpenLoopRollout100);

void BM_Noise(benchmark::State& st) {
  const auto c = detail::make_constants(circle_model(), circle_settings(1));
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(sample_noise(c, n++, 3));
}
BENCHMARK(BM_Noise);
}  // namespace

BENCHMARK_MAIN();
