// One controller iteration on the planar double integrator (circle task, robust cost):
//  - RMPPI: 1024 samples x 100 steps (AIS) + 9 x 64 candidate samples (NSP), iLQG gains recomputed
//    along the nominal each step; threads as the argument.
//  - MPPI and Tube-MPPI with the same sample count, for reference.
//  - The sampling core alone (rollout steps per second).
// The real state alternates between two values so that the nominal state propagation does work.
#include <benchmark/benchmark.h>

#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/rmppi.hpp"
#include "ccmkit/systems/double_integrator.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {
using DI = DoubleIntegrator<double>;
using Model = ControlAffineModel<DI, ForwardEuler>;
using State = Vec<double, 4>;
using Ilqg = IlqgTrackingFeedback<Model>;

Model model() {
  Model m;
  m.dt = 0.02;
  return m;
}

Settings<double, 2> settings(int threads) {
  Settings<double, 2> s;
  s.samples = 1024;
  s.horizon = 100;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.lambda = 5.0;
  s.sigma = 0.5 * Mat<double, 2, 2>::Identity();
  s.alpha = 1000.0;
  s.control_lower = Vec<double, 2>::Constant(-5);
  s.control_upper = Vec<double, 2>::Constant(5);
  s.threads = threads;
  return s;
}

Ilqg ilqg_feedback() {
  Ilqg fb;
  fb.model = model();
  fb.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  fb.R = 0.2 * Mat<double, 2, 2>::Identity();
  fb.Qf = fb.Q;
  return fb;
}

CircleCost<double> robust_cost() {
  CircleCost<double> c;
  c.robust = true;
  return c;
}

State start(int k) {
  State x;
  x << 2.0, 0.0, (k % 2 == 0 ? 0.0 : 0.3), 2.0;
  return x;
}

void BM_RmppiIteration_Ilqg(benchmark::State& st) {
  Rmppi<Model, CircleCost<double>, Ilqg> ctrl(model(), robust_cost(), settings(static_cast<int>(st.range(0))), ilqg_feedback());
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(start(k++)));
}
BENCHMARK(BM_RmppiIteration_Ilqg)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_TubeMppiIteration_Ilqg(benchmark::State& st) {
  TubeMppi<Model, CircleCost<double>, Ilqg> ctrl(model(), robust_cost(), settings(static_cast<int>(st.range(0))), ilqg_feedback());
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(start(k++)));
}
BENCHMARK(BM_TubeMppiIteration_Ilqg)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MppiIteration(benchmark::State& st) {
  Mppi<Model, CircleCost<double>> ctrl(model(), robust_cost(), settings(static_cast<int>(st.range(0))));
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(start(k++)));
}
BENCHMARK(BM_MppiIteration)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Single-threaded sampling core: one augmented rollout of 100 steps with a gain schedule.
void BM_AugmentedRollout100(benchmark::State& st) {
  const Model m = model();
  const auto c = detail::make_constants(m, settings(1));
  std::vector<Vec<double, 2>> U(100, Vec<double, 2>::Zero());
  Ilqg fb = ilqg_feedback();
  std::vector<State> xs(101, start(0));
  for (int t = 0; t < 100; ++t) xs[static_cast<std::size_t>(t + 1)] = m.step(xs[static_cast<std::size_t>(t)], U[static_cast<std::size_t>(t)]);
  fb.update(xs.data(), U.data(), 100);
  const auto view = fb.feedback();
  const auto cost = robust_cost();
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(augmented_rollout(m, cost, view, c, start(1), start(0), U.data(), 100, n++, nullptr));
  st.SetItemsProcessed(st.iterations() * 100);
}
BENCHMARK(BM_AugmentedRollout100);

void BM_OpenLoopRollout100(benchmark::State& st) {
  const Model m = model();
  const auto c = detail::make_constants(m, settings(1));
  std::vector<Vec<double, 2>> U(100, Vec<double, 2>::Zero());
  const auto cost = robust_cost();
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(open_loop_rollout(m, cost, c, start(0), U.data(), 100, n++, nullptr));
  st.SetItemsProcessed(st.iterations() * 100);
}
BENCHMARK(BM_OpenLoopRollout100);

void BM_Noise(benchmark::State& st) {
  const auto c = detail::make_constants(model(), settings(1));
  int n = 0;
  for (auto _ : st) benchmark::DoNotOptimize(sample_noise(c, n++, 3));
}
BENCHMARK(BM_Noise);
}  // namespace

BENCHMARK_MAIN();
