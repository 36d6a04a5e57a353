// The sampling core on the GPU: the same CCMKIT_HD code regenerates the CPU's noise bit for bit
// (Philox words) and, in double precision, the CPU's augmented-rollout costs (Algorithm 2, with
// a time-varying gain schedule and the robust circle cost) to rounding.
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <vector>

#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/rmppi/sampling.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/double_integrator.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {
using Model = DiscretizedSystem<DoubleIntegrator<double>, ForwardEuler>;
using State = Vec<double, 4>;
using Control = Vec<double, 2>;
using Fb = ilqg::GainScheduleFeedback<Model>;

__global__ void philox_kernel(int n, std::uint32_t* out) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const Philox4x32 r = philox4x32_10(Philox4x32{{std::uint32_t(i), 7u, 3u, 1u << 16}}, 0x12345678u, 0x9abcdef0u);
  for (int j = 0; j < 4; ++j) out[4 * i + j] = r.v[j];
}

__global__ void rollout_kernel(Model model, CircleCost<double> cost, Fb fb, SamplerConstants<double, 2> c, State x0, State xn0,
                               const Control* U, int T, int N, AugmentedCosts<double>* out, Control* eps) {
  const int n = blockIdx.x * blockDim.x + threadIdx.x;
  if (n >= N) return;
  out[n] = augmented_rollout(model, cost, fb, c, x0, xn0, U, T, n, eps + n * T);
}
}  // namespace

TEST_CASE("GPU Philox words equal the CPU's", "[rmppi][gpu]") {
  const int n = 4096;
  std::uint32_t* d = nullptr;
  REQUIRE(cudaMalloc(&d, sizeof(std::uint32_t) * 4 * n) == cudaSuccess);
  philox_kernel<<<(n + 127) / 128, 128>>>(n, d);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  std::vector<std::uint32_t> h(4 * n);
  cudaMemcpy(h.data(), d, sizeof(std::uint32_t) * 4 * n, cudaMemcpyDeviceToHost);
  cudaFree(d);
  for (int i = 0; i < n; ++i) {
    const Philox4x32 r = philox4x32_10(Philox4x32{{std::uint32_t(i), 7u, 3u, 1u << 16}}, 0x12345678u, 0x9abcdef0u);
    for (int j = 0; j < 4; ++j) REQUIRE(h[4 * i + j] == r.v[j]);
  }
}

TEST_CASE("GPU augmented rollouts (double) reproduce the CPU's noise and costs", "[rmppi][gpu]") {
  Model model;
  model.dt = 0.02;
  CircleCost<double> cost;
  cost.robust = true;
  Settings<double, 2> s;
  s.sigma << 0.5, 0.1, 0.1, 0.4;
  s.beta = 0.2;
  s.alpha = 50;
  s.control_lower = Control::Constant(-5);
  s.control_upper = Control::Constant(5);
  s.seed = 42;
  validate(s);
  SamplerConstants<double, 2> c;
  linalg::cholesky<double, 2>(s.sigma, c.sigma_chol);
  c.sigma_inv = linalg::cholesky_inverse<double, 2>(c.sigma_chol);
  c.lambda = s.lambda;
  c.control_cost = s.lambda * (1 - s.beta);
  c.nominal_control_cost = s.lambda;
  c.alpha = s.alpha;
  c.lower = s.control_lower;
  c.upper = s.control_upper;
  c.key = NoiseKey{42, 5, 0};
  const int T = 100, N = 1024;
  std::vector<Control> U(T, Control(0.2, -0.1));
  std::vector<State> xs(T + 1);
  xs[0] << 2.0, 0.0, 0.0, 2.0;
  for (int t = 0; t < T; ++t) xs[t + 1] = model.step(xs[t], U[t]);
  // Time-varying gains with both control channels coupled to all states (ilqg::compute_tracking_gains
  // itself cannot be instantiated in a .cu translation unit: its Eigen LLT is host-only).
  struct {
    std::vector<Fb::Gain> K;
  } gains;
  gains.K.resize(T);
  for (int t = 0; t < T; ++t) {
    gains.K[t] << -4.0, -0.3 * t / T, -3.0, 0.1, 0.2, -5.0 + 0.01 * t, -0.1, -2.5;
  }
  State x0 = xs[0];
  x0(2) += 0.4;
  Control* dU = nullptr;
  Control* deps = nullptr;
  AugmentedCosts<double>* dout = nullptr;
  Fb::Gain* dK = nullptr;
  REQUIRE(cudaMalloc(&dU, sizeof(Control) * T) == cudaSuccess);
  REQUIRE(cudaMalloc(&deps, sizeof(Control) * T * N) == cudaSuccess);
  REQUIRE(cudaMalloc(&dout, sizeof(AugmentedCosts<double>) * N) == cudaSuccess);
  REQUIRE(cudaMalloc(&dK, sizeof(Fb::Gain) * T) == cudaSuccess);
  cudaMemcpy(dU, U.data(), sizeof(Control) * T, cudaMemcpyHostToDevice);
  cudaMemcpy(dK, gains.K.data(), sizeof(Fb::Gain) * T, cudaMemcpyHostToDevice);
  rollout_kernel<<<(N + 127) / 128, 128>>>(model, cost, Fb{dK, T}, c, x0, xs[0], dU, T, N, dout, deps);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  std::vector<AugmentedCosts<double>> gpu(N);
  std::vector<Control> geps(std::size_t(T) * N);
  cudaMemcpy(gpu.data(), dout, sizeof(AugmentedCosts<double>) * N, cudaMemcpyDeviceToHost);
  cudaMemcpy(geps.data(), deps, sizeof(Control) * T * N, cudaMemcpyDeviceToHost);
  cudaFree(dU);
  cudaFree(deps);
  cudaFree(dout);
  cudaFree(dK);
  const Fb fb{gains.K.data(), T};
  std::vector<Control> ceps(T);
  double max_eps = 0, max_cost = 0;
  for (int n = 0; n < N; ++n) {
    const auto r = augmented_rollout(model, cost, fb, c, x0, xs[0], U.data(), T, n, ceps.data());
    for (int t = 0; t < T; ++t) max_eps = std::max(max_eps, (ceps[t] - geps[std::size_t(n) * T + t]).norm());
    const double scale = 1 + std::abs(r.real);
    max_cost = std::max({max_cost, std::abs(r.real - gpu[n].real) / scale, std::abs(r.nominal - gpu[n].nominal) / scale,
                         std::abs(r.hat - gpu[n].hat) / scale, std::abs(r.nominal_state - gpu[n].nominal_state) / scale});
  }
  INFO("max |eps_cpu - eps_gpu| = " << max_eps << ", max relative cost difference " << max_cost);
  CHECK(max_eps < 1e-12);
  CHECK(max_cost < 1e-9);
}
