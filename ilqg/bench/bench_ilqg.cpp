// iLQG benchmarks on PVTOL (RK4, dt = 0.02 s, horizon 100, rotor limits, box-QP):
//  - a full solve from a perturbed hover start (to convergence, tolerance 1e-9 relative),
//  - one Riccati backward pass (linearisation excluded) along a fixed trajectory.
#include <benchmark/benchmark.h>

#include "ccmkit/ilqg/ilqg.hpp"
#include "ccmkit/systems/systems.hpp"

using namespace ccmkit;
using namespace ccmkit::ilqg;

namespace {
using PV = DiscretizedSystem<Pvtol<double>, RungeKutta4>;
constexpr int kHorizon = 100;

struct Problem {
  PV model{{}, 0.02};
  QuadraticTrackingCost<double, 6, 2> cost{Mat<double, 6, 6>::Identity(), Mat<double, 2, 2>::Identity() * 0.1,
                                           Mat<double, 6, 6>::Identity() * 50, {PV::State::Zero()},
                                           {Pvtol<double>{}.hover_control()}};
  PV::State x0 = (PV::State() << 1.0, -0.5, 0.3, 0.5, -0.3, 0.2).finished();
  std::vector<PV::Control> us = std::vector<PV::Control>(kHorizon, Pvtol<double>{}.hover_control());
  std::vector<PV::State> xs;
  Problem() {
    xs.push_back(x0);
    for (const auto& u : us) xs.push_back(model.step(xs.back(), u));
  }
};
}  // namespace

static void BM_IlqgSolvePvtol(benchmark::State& state) {
  Problem p;
  IlqgSolver solver(p.model, p.cost, kHorizon, p.model.control_lower(), p.model.control_upper());
  int iterations = 0;
  for (auto _ : state) {
    auto r = solver.solve(p.xs, p.us, 200);
    iterations = r.iterations;
    if (!r.converged()) state.SkipWithError("iLQG did not converge");
    benchmark::DoNotOptimize(r.cost);
  }
  state.counters["ilqg_iterations"] = iterations;
}
BENCHMARK(BM_IlqgSolvePvtol)->Unit(benchmark::kMillisecond);

static void BM_BackwardPassPvtol(benchmark::State& state) {
  Problem p;
  BackwardPassWorkspace<PV> ws;
  ws.resize(kHorizon);
  for (int t = 0; t < kHorizon; ++t) {
    ws.jacobians[std::size_t(t)] = p.model.jacobians(p.xs[std::size_t(t)], p.us[std::size_t(t)]);
    ws.running[std::size_t(t)] = p.cost.running_derivatives(t, p.xs[std::size_t(t)], p.us[std::size_t(t)]);
  }
  ws.terminal = p.cost.terminal_derivatives(p.xs.back());
  const auto mode = static_cast<ControlLimits>(state.range(0));
  for (auto _ : state) {
    const bool ok = riccati_backward_pass(ws, 1e-6, mode, p.us, p.model.control_lower(), p.model.control_upper());
    benchmark::DoNotOptimize(ok);
    benchmark::DoNotOptimize(ws.K.data());
  }
}
BENCHMARK(BM_BackwardPassPvtol)
    ->Arg(static_cast<int>(ControlLimits::kNone))
    ->Arg(static_cast<int>(ControlLimits::kBoxQp))
    ->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
