// The batched SIMD executor (batched.hpp) against the scalar executor, in float, in the same run:
//  - differential-drive MPPI (bench_diff_drive's problem), 2048 samples x 100 steps, 1 and 2 threads:
//    one optimize() from the start state, warm-started from the previous sequence;
//  - double-integrator RMPPI (circle_bench.hpp's problem in float), 1024 x 100 + 9 x 64 candidate
//    samples, iLQG gains recomputed along the nominal every step, 1 and 2 threads;
//  - Manchester-3 RMPPI with CCM feedback inside every real rollout (the committed certified
//    metric, a warm-started geodesic per sample and step), 256 samples x 30 steps + 9 x 64, 2 threads.
// Arguments: (executor: 0 scalar, 1 batched, threads).
#include <benchmark/benchmark.h>

#include <string>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/examples/diff_drive_benchmark.hpp"
#include "ccmkit/rmppi/batched.hpp"
#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/systems/double_integrator.hpp"
#include "ccmkit/systems/manchester3.hpp"
#include "circle_bench.hpp"

#ifndef CCMKIT_SOURCE_DIR
#error "CCMKIT_SOURCE_DIR must be defined (the committed Manchester-3 metric is read from the source tree)"
#endif

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

template <class Exec>
void diff_drive_mppi(benchmark::State& st) {
  const DiffDriveBenchmark<float> bench;
  const int samples = 2048, threads = static_cast<int>(st.range(1));
  Mppi<DiffDriveModel<float>, DiffDriveCost<float>, Exec> mppi(bench.model(), bench.cost(), bench.settings(samples, threads, 2409));
  const auto x0 = bench.start();
  for (auto _ : st) benchmark::DoNotOptimize(mppi.optimize(x0));
  st.SetItemsProcessed(st.iterations() * samples * DiffDriveBenchmark<float>::kHorizon);  // rollout steps
}
void BM_DiffDriveMppi(benchmark::State& st) {
  if (st.range(0) == 0) {
    diff_drive_mppi<ScalarRollouts>(st);
  } else {
    diff_drive_mppi<SimdRollouts>(st);
  }
}
BENCHMARK(BM_DiffDriveMppi)
    ->ArgNames({"batched", "threads"})
    ->ArgsProduct({{0, 1}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

using DI = DiscretizedSystem<DoubleIntegrator<float>, ForwardEuler>;
using Ilqg = IlqgTrackingFeedback<DI>;

template <class Exec>
void circle_rmppi(benchmark::State& st) {
  auto ilqg = bench::circle_model();  // the double set-up, cast to float
  IlqgTrackingFeedback<bench::Model> fb;
  fb.model = ilqg;
  fb.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  fb.R = 0.2 * Mat<double, 2, 2>::Identity();
  fb.Qf = fb.Q;
  const auto s = scalar_cast<float>(bench::circle_settings(static_cast<int>(st.range(1))));
  Rmppi<DI, CircleCost<float>, Ilqg, Exec> ctrl(scalar_cast<float>(ilqg), scalar_cast<float>(bench::robust_circle_cost()), s,
                                                scalar_cast<float>(fb));
  int k = 0;
  for (auto _ : st) benchmark::DoNotOptimize(ctrl.step(bench::circle_start(k++).cast<float>()));
  st.SetItemsProcessed(st.iterations() * (1024 + 9 * 64) * 100);
}
void BM_CircleRmppiIlqg(benchmark::State& st) {
  if (st.range(0) == 0) {
    circle_rmppi<ScalarRollouts>(st);
  } else {
    circle_rmppi<SimdRollouts>(st);
  }
}
BENCHMARK(BM_CircleRmppiIlqg)
    ->ArgNames({"batched", "threads"})
    ->ArgsProduct({{0, 1}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

using M3 = DiscretizedSystem<Manchester3<float>, ForwardEuler>;
using M3Ccm = ccm::CcmFeedback<Manchester3<float>, 8>;

template <class Exec>
void manchester3_ccm(benchmark::State& st) {
  static const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json");
  ccm::GeodesicSettings g;
  g.tolerance = 1e-6;
  const M3Ccm fb(Manchester3<float>{}, ccm::to_polynomial_metric<float, 3, 8>(data), g);
  M3 m;
  m.dt = 0.02f;
  Settings<float, 1> s;
  s.samples = 256;
  s.horizon = 30;
  s.candidates = 9;
  s.candidate_samples = 64;
  s.lambda = 5.0f;
  s.sigma = 0.5f * Mat<float, 1, 1>::Identity();
  s.alpha = 50.0f;
  s.threads = static_cast<int>(st.range(1));
  QuadraticTrackingCost<float, 3> cost;
  cost.Qf = 5.0f * Mat<float, 3, 3>::Identity();
  Rmppi<M3, QuadraticTrackingCost<float, 3>, FixedFeedback<M3Ccm>, Exec> ctrl(m, cost, s, FixedFeedback<M3Ccm>{fb});
  Vec<float, 3> x(2.0f, -1.0f, 1.5f);
  ctrl.set_nominal_state(Vec<float, 3>(1.9f, -1.0f, 1.4f));
  int k = 0;
  for (auto _ : st) {
    const auto r = ctrl.step(x);
    x = m.step(x, r.u_applied);
    if (++k % 50 == 0) x = Vec<float, 3>(2.0f, -1.0f, 1.5f);
    benchmark::DoNotOptimize(r);
  }
  st.SetItemsProcessed(st.iterations() * 256 * 30);  // real rollout steps, one geodesic each
}
void BM_Manchester3RmppiCcm(benchmark::State& st) {
  if (st.range(0) == 0) {
    manchester3_ccm<ScalarRollouts>(st);
  } else {
    manchester3_ccm<SimdRollouts>(st);
  }
}
BENCHMARK(BM_Manchester3RmppiCcm)
    ->ArgNames({"batched", "threads"})
    ->ArgsProduct({{0, 1}, {2}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
