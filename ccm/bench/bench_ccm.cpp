// Geodesic and CCM feedback timings on Manchester-3 with the certified polynomial metric
// (offline/metrics/manchester3.json, degree 2 in (x1, x2)), Chebyshev degree 3 / 8 nodes by
// default. The (x_nom, x) pairs come from a closed-loop run (RK4, dt = 0.01 s, min-norm law), so
// "warm" is what a controller sees: each solve starts from the previous step's geodesic.
//
//   ./build/ccm/bench/bench_ccm --benchmark_repetitions=5 --benchmark_report_aggregates_only=true

#include <benchmark/benchmark.h>

#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/geodesic_backends.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/systems/manchester3.hpp"

using namespace ccmkit;

namespace {
using Metric = ccm::PolynomialDualMetric<double, 3, 8>;
using Feedback = ccm::CcmFeedback<Manchester3<double>, 8, 5, 12>;
using Geodesic = ccm::GeodesicResult<double, 3, 5>;

struct Fixture {
  Manchester3<double> sys;
  Metric metric;
  std::vector<Eigen::Vector3d> x, xn;
  std::vector<double> u;
};

const Fixture& fixture() {
  static const Fixture fx = [] {
    Fixture f;
    const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json",
                                            ccm::signature_of<Manchester3<double>>());
    f.metric = ccm::to_polynomial_metric<double, 3, 8>(data);
    ccm::CcmFeedbackSettings fs;
    fs.saturate = false;
    const Feedback fb(f.sys, f.metric, {}, fs);
    // Several closed-loop runs from different initial errors, 300 steps each.
    const double dt = 0.01;
    for (int run = 0; run < 4; ++run) {
      Eigen::Vector3d xn(0.1 * run, -0.1, 0.05), x = xn + Eigen::Vector3d(0.6, -0.5 + 0.2 * run, 0.4);
      Geodesic warm;
      for (int n = 0; n < 300; ++n) {
        const double t = n * dt;
        const Eigen::Matrix<double, 1, 1> un(0.3 * std::sin(0.8 * t));
        f.x.push_back(x);
        f.xn.push_back(xn);
        f.u.push_back(un(0));
        const auto r = fb.compute(x, xn, un, &warm);  // explicit Euler is enough for test data
        x += dt * (f.sys.f(x) + f.sys.B(x) * (un + r.k));
        xn += dt * (f.sys.f(xn) + f.sys.B(xn) * un);
      }
    }
    return f;
  }();
  return fx;
}

ccm::GeodesicSettings settings_for(int degree, int nodes) {
  ccm::GeodesicSettings s;
  s.degree = degree;
  s.nodes = nodes;
  return s;
}

void geodesic(benchmark::State& state, ccm::GeodesicBackend backend, bool warm) {
  const Fixture& f = fixture();
  if (!ccm::geodesic_backend_available(backend)) {
    state.SkipWithError("back end not built");
    return;
  }
  const ccm::GeodesicSolver<double, 3, 5, 12> solver(settings_for(int(state.range(0)), int(state.range(1))));
  std::size_t i = 0;
  Geodesic prev, out;
  long iterations = 0, solves = 0, not_converged = 0;
  for (auto _ : state) {
    // the previous step's geodesic; at the start of a run (every 300 pairs) a cold start
    const bool use_warm = warm && i % 300 != 0 && prev.degree > 0;
    ccm::solve_geodesic(backend, solver, f.metric, f.xn[i], f.x[i], use_warm ? &prev : nullptr, out);
    benchmark::DoNotOptimize(out.energy);
    iterations += out.iterations;
    not_converged += out.converged ? 0 : 1;
    ++solves;
    prev = out;
    i = (i + 1) % f.x.size();
  }
  state.counters["iters"] = double(iterations) / double(solves);
  state.counters["not_conv"] = double(not_converged);
}

void feedback(benchmark::State& state, bool warm) {
  const Fixture& f = fixture();
  ccm::CcmFeedbackSettings fs;
  const Feedback fb(f.sys, f.metric, settings_for(int(state.range(0)), int(state.range(1))), fs);
  std::size_t i = 0;
  Geodesic g;
  for (auto _ : state) {
    if (!warm || i % 300 == 0) g = Geodesic{};
    const Eigen::Matrix<double, 1, 1> un(f.u[i]);
    const auto k = fb(0, f.x[i], f.xn[i], un, g);  // the TrackingFeedback path with a carried geodesic
    benchmark::DoNotOptimize(k);
    i = (i + 1) % f.x.size();
  }
}

void geodesic_float(benchmark::State& state) {
  const Fixture& f = fixture();
  const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json");
  const auto metric = ccm::to_polynomial_metric<float, 3, 8>(data);
  auto s = settings_for(int(state.range(0)), int(state.range(1)));
  s.tolerance = 1e-6;
  const ccm::GeodesicSolver<float, 3, 5, 12> solver(s);
  std::size_t i = 0;
  ccm::GeodesicResult<float, 3, 5> prev, out;
  for (auto _ : state) {
    const bool use_warm = i % 300 != 0 && prev.degree > 0;
    solver.solve(metric, f.xn[i].cast<float>().eval(), f.x[i].cast<float>().eval(), use_warm ? &prev : nullptr, out);
    benchmark::DoNotOptimize(out.energy);
    prev = out;
    i = (i + 1) % f.x.size();
  }
}

void degree_args(benchmark::internal::Benchmark* b) {
  b->Args({3, 8})->Args({4, 9})->Args({5, 11});
}
}  // namespace

BENCHMARK_CAPTURE(geodesic, builtin_cold, ccm::GeodesicBackend::Builtin, false)->Apply(degree_args);
BENCHMARK_CAPTURE(geodesic, builtin_warm, ccm::GeodesicBackend::Builtin, true)->Apply(degree_args);
BENCHMARK_CAPTURE(geodesic, nlopt_cold, ccm::GeodesicBackend::NLopt, false)->Apply(degree_args);
BENCHMARK_CAPTURE(geodesic, nlopt_warm, ccm::GeodesicBackend::NLopt, true)->Apply(degree_args);
BENCHMARK_CAPTURE(geodesic, ceres_cold, ccm::GeodesicBackend::Ceres, false)->Apply(degree_args);
BENCHMARK_CAPTURE(geodesic, ceres_warm, ccm::GeodesicBackend::Ceres, true)->Apply(degree_args);
BENCHMARK_CAPTURE(feedback, min_norm_cold, false)->Apply(degree_args);
BENCHMARK_CAPTURE(feedback, min_norm_warm, true)->Apply(degree_args);
BENCHMARK(geodesic_float)->Apply(degree_args);

BENCHMARK_MAIN();
