// The differential-drive benchmark inside CUDA kernels, unchanged: DiffDriveModel, DiffDriveCost and
// its ObstacleCostMap view (cells in device memory) are passed to a kernel by value and run
// open_loop_rollout there. Double reproduces the CPU's costs to rounding; float agrees with the CPU's
// float to single-precision accuracy. The rollouts start near the obstacles and leave the map, so
// the bilinear reads, the clamped borders and the off-map value are all exercised.
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "ccmkit/rmppi/controllers.hpp"
#include "ccmkit/examples/diff_drive_benchmark.hpp"
#include "ccmkit/rmppi/sampling.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {

template <class S>
__global__ void diff_drive_rollouts(DiffDriveModel<S> model, DiffDriveCost<S> cost, SamplerConstants<S, 2> c,
                                    const Vec<S, 3>* x0, const Vec<S, 2>* U, int T, int N, OpenLoopCosts<S>* out) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  out[n] = open_loop_rollout(model, cost, c, x0[n % 8], U, T, n, nullptr);
}

// The CPU and GPU costs of N rollouts of the benchmark problem in scalar S; returns the largest
// relative difference of the state and total costs.
template <class S>
double max_gpu_cpu_difference(HeadingCostForm form, double* max_obstacle_share) {
  const DiffDriveBenchmark<S> bench(form);
  const int T = 100, N = 2048;
  auto settings = bench.settings(N, 1, 17);
  settings.beta = S(0.5);
  validate(settings);
  SamplerConstants<S, 2> c = rmppi::detail::make_constants(bench.model(), settings);  // what the controllers use
  c.key = NoiseKey{17, 3, 0};
  std::vector<Vec<S, 2>> U(T);
  for (int t = 0; t < T; ++t) U[t] << S(0.45), S(0.5) * std::sin(S(0.05) * S(t));
  std::vector<Vec<S, 3>> x0(8);
  const auto obstacles = diff_drive_benchmark_obstacles();
  for (int i = 0; i < 8; ++i) {
    const CircularObstacle& o = obstacles[i % 3];
    x0[i] << S(o.x - 0.6 + 0.1 * i), S(o.y - 0.5), S(0.4 * i - 1.0);
  }
  x0[7] << S(10.6), S(10.7), S(0.8);  // drives off the map's upper right corner

  S* d_cells = nullptr;
  Vec<S, 3>* d_x0 = nullptr;
  Vec<S, 2>* d_U = nullptr;
  OpenLoopCosts<S>* d_out = nullptr;
  REQUIRE(cudaMalloc(&d_cells, sizeof(S) * bench.cells().size()) == cudaSuccess);
  REQUIRE(cudaMalloc(&d_x0, sizeof(Vec<S, 3>) * x0.size()) == cudaSuccess);
  REQUIRE(cudaMalloc(&d_U, sizeof(Vec<S, 2>) * T) == cudaSuccess);
  REQUIRE(cudaMalloc(&d_out, sizeof(OpenLoopCosts<S>) * N) == cudaSuccess);
  cudaMemcpy(d_cells, bench.cells().data(), sizeof(S) * bench.cells().size(), cudaMemcpyHostToDevice);
  cudaMemcpy(d_x0, x0.data(), sizeof(Vec<S, 3>) * x0.size(), cudaMemcpyHostToDevice);
  cudaMemcpy(d_U, U.data(), sizeof(Vec<S, 2>) * T, cudaMemcpyHostToDevice);
  DiffDriveCost<S> device_cost = bench.cost();
  device_cost.map.cells = d_cells;  // the same view, pointing at the device copy
  diff_drive_rollouts<S><<<(N + 127) / 128, 128>>>(bench.model(), device_cost, c, d_x0, d_U, T, N, d_out);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  std::vector<OpenLoopCosts<S>> gpu(N);
  cudaMemcpy(gpu.data(), d_out, sizeof(OpenLoopCosts<S>) * N, cudaMemcpyDeviceToHost);
  cudaFree(d_cells);
  cudaFree(d_x0);
  cudaFree(d_U);
  cudaFree(d_out);

  const auto cost = bench.cost();
  auto no_obstacles = cost;
  no_obstacles.obstacle_weight = S(0);
  double max_rel = 0;
  *max_obstacle_share = 0;
  for (int n = 0; n < N; ++n) {
    const auto r = open_loop_rollout(bench.model(), cost, c, x0[n % 8], U.data(), T, n, nullptr);
    const auto r0 = open_loop_rollout(bench.model(), no_obstacles, c, x0[n % 8], U.data(), T, n, nullptr);
    REQUIRE(std::isfinite(double(gpu[n].total)));
    const double scale = 1 + std::abs(double(r.total));
    max_rel = std::max({max_rel, std::abs(double(r.state) - double(gpu[n].state)) / scale,
                        std::abs(double(r.total) - double(gpu[n].total)) / scale});
    *max_obstacle_share = std::max(*max_obstacle_share, double(r.state - r0.state) / double(r.state));
  }
  return max_rel;
}

}  // namespace

TEST_CASE("GPU diff-drive rollouts (double) reproduce the CPU's costs", "[rmppi][gpu][diff_drive]") {
  for (HeadingCostForm form : {HeadingCostForm::kOneMinusCos, HeadingCostForm::kAbsWrapped}) {
    double share = 0;
    const double d = max_gpu_cpu_difference<double>(form, &share);
    std::printf("diff drive GPU vs CPU, double, heading form %d: max relative cost difference %.3g (obstacle share up to %.2f)\n",
                int(form), d, share);
    CHECK(d < 1e-9);  // as test_rmppi_gpu for the augmented rollouts
    CHECK(share > 0.2);  // the map term matters in these rollouts
  }
}

TEST_CASE("GPU diff-drive rollouts (float) agree with the CPU's float", "[rmppi][gpu][diff_drive]") {
  double share = 0;
  const double d = max_gpu_cpu_difference<float>(HeadingCostForm::kOneMinusCos, &share);
  std::printf("diff drive GPU vs CPU, float: max relative cost difference %.3g\n", d);
  CHECK(d < 1e-4);
}
