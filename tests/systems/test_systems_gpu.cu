// The same model code on the GPU (float) and CPU (double): f, B, A and an RK4 step evaluated in a
// kernel agree with the double-precision host evaluation to float accuracy.
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <random>
#include <vector>

#include "ccmkit/systems/systems.hpp"

using namespace ccmkit;

namespace {

template <class Sys>
__global__ void evaluate_kernel(Sys sys, const float* xs, const float* us, int n, float dt, float* out) {
  constexpr int NX = Sys::kNX, NU = Sys::kNU;
  constexpr int stride = NX + NX * NU + NX * NX + NX;
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  typename Sys::State x;
  typename Sys::Control u;
  for (int j = 0; j < NX; ++j) x(j) = xs[i * NX + j];
  for (int j = 0; j < NU; ++j) u(j) = us[i * NU + j];
  float* o = out + i * stride;
  const typename Sys::State f = sys.f(x);
  const typename Sys::InputMatrix B = sys.B(x);
  const typename Sys::StateMatrix A = sys.A(x);
  const typename Sys::State xn = RungeKutta4::step(sys, x, u, dt);
  for (int j = 0; j < NX; ++j) o[j] = f(j);
  for (int j = 0; j < NX * NU; ++j) o[NX + j] = B.data()[j];
  for (int j = 0; j < NX * NX; ++j) o[NX + NX * NU + j] = A.data()[j];
  for (int j = 0; j < NX; ++j) o[NX + NX * NU + NX * NX + j] = xn(j);
}

template <template <class> class Model>
void compare_gpu_cpu() {
  using SysF = Model<float>;
  using SysD = Model<double>;
  constexpr int NX = SysD::kNX, NU = SysD::kNU;
  constexpr int stride = NX + NX * NU + NX * NX + NX;
  const int n = 512;
  const float dt = 0.01f;
  const SysD sysd;
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> U(0, 1);
  std::vector<float> xs(n * NX), us(n * NU);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < NX; ++j) xs[i * NX + j] = float(sysd.state_lower()(j) + (sysd.state_upper()(j) - sysd.state_lower()(j)) * U(rng));
    for (int j = 0; j < NU; ++j) us[i * NU + j] = float(sysd.control_lower()(j) + (sysd.control_upper()(j) - sysd.control_lower()(j)) * U(rng));
  }
  float *dx = nullptr, *du = nullptr, *dout = nullptr;
  REQUIRE(cudaMalloc(&dx, xs.size() * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&du, us.size() * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dout, std::size_t(n) * stride * sizeof(float)) == cudaSuccess);
  cudaMemcpy(dx, xs.data(), xs.size() * sizeof(float), cudaMemcpyHostToDevice);
  cudaMemcpy(du, us.data(), us.size() * sizeof(float), cudaMemcpyHostToDevice);
  evaluate_kernel<<<(n + 127) / 128, 128>>>(SysF{}, dx, du, n, dt, dout);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  std::vector<float> out(std::size_t(n) * stride);
  cudaMemcpy(out.data(), dout, out.size() * sizeof(float), cudaMemcpyDeviceToHost);
  cudaFree(dx);
  cudaFree(du);
  cudaFree(dout);

  double worst = 0;
  for (int i = 0; i < n; ++i) {
    typename SysD::State x;
    typename SysD::Control u;
    for (int j = 0; j < NX; ++j) x(j) = xs[i * NX + j];
    for (int j = 0; j < NU; ++j) u(j) = us[i * NU + j];
    std::vector<double> ref;
    const auto f = sysd.f(x);
    const auto B = sysd.B(x);
    const auto A = sysd.A(x);
    const auto xn = RungeKutta4::step(sysd, x, u, double(dt));
    for (int j = 0; j < NX; ++j) ref.push_back(f(j));
    for (int j = 0; j < NX * NU; ++j) ref.push_back(B.data()[j]);
    for (int j = 0; j < NX * NX; ++j) ref.push_back(A.data()[j]);
    for (int j = 0; j < NX; ++j) ref.push_back(xn(j));
    for (int j = 0; j < stride; ++j)
      worst = std::max(worst, std::abs(out[i * stride + j] - ref[j]) / std::max(1.0, std::abs(ref[j])));
  }
  INFO(SysD::name() << ": worst relative GPU/CPU difference " << worst);
  CHECK(worst < 1e-4);
}

}  // namespace

TEST_CASE("GPU model evaluation matches the CPU", "[systems][gpu]") {
  compare_gpu_cpu<DoubleIntegrator>();
  compare_gpu_cpu<Manchester3>();
  compare_gpu_cpu<Pvtol>();
  compare_gpu_cpu<FlexibleLink>();
  compare_gpu_cpu<KinematicCar>();
  compare_gpu_cpu<CartPendulum>();  // state-dependent B(x)
}
