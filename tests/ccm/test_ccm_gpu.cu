// The geodesic solver and the CCM feedback run unchanged in a CUDA kernel (float): the kernel's
// energies and corrections agree with the same float code on the host and with double on the host.
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <random>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/systems/manchester3.hpp"

using namespace ccmkit;

namespace {

template <class FB>
__global__ void feedback_kernel(FB fb, const float* xs, const float* xns, const float* us, int n, float* k_out,
                                float* e_out, int* iterations_out, int* ok_out) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  typename FB::State x, xn;
  typename FB::Control u;
  for (int j = 0; j < FB::NX; ++j) {
    x(j) = xs[i * FB::NX + j];
    xn(j) = xns[i * FB::NX + j];
  }
  u(0) = us[i];
  typename FB::Result r;
  typename FB::Geodesic g;
  fb.evaluate(x, xn, u, nullptr, r, g);
  // A warm-started second call through the TrackingFeedback overload with a carried geodesic.
  const typename FB::Control k_warm = fb(0, x, xn, u, g);
  k_out[i] = r.k(0);
  e_out[i] = r.energy;
  iterations_out[i] = r.geodesic_iterations;
  ok_out[i] = (r.valid && r.geodesic_converged && k_warm(0) == k_warm(0)) ? 1 : 0;
}

}  // namespace

TEST_CASE("CCM feedback in a CUDA kernel matches the host", "[ccm][gpu]") {
  const auto data = ccm::load_metric_file(std::string(CCMKIT_SOURCE_DIR) + "/offline/metrics/manchester3.json");
  const auto mf = ccm::to_polynomial_metric<float, 3, 8>(data);
  const auto md = ccm::to_polynomial_metric<double, 3, 8>(data);
  ccm::GeodesicSettings gf;
  gf.tolerance = 1e-6;
  using FBF = ccm::CcmFeedback<Manchester3<float>, 8>;
  using FBD = ccm::CcmFeedback<Manchester3<double>, 8>;
  ccm::CcmFeedbackSettings fs;
  fs.saturate = false;
  const FBF fbf(Manchester3<float>{}, mf, gf, fs);
  const FBD fbd(Manchester3<double>{}, md, {}, fs);

  const int n = 1024;
  std::mt19937_64 rng(51);
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<float> xs(3 * n), xns(3 * n), us(n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < 3; ++j) {
      xns[3 * i + j] = float(1.2 * U(rng));
      xs[3 * i + j] = float(xns[3 * i + j] + 0.6 * U(rng));
    }
    us[i] = float(0.3 * U(rng));
  }
  float *dx, *dxn, *du, *dk, *de;
  int *dit, *dok;
  REQUIRE(cudaMalloc(&dx, 3 * n * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dxn, 3 * n * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&du, n * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dk, n * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&de, n * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dit, n * sizeof(int)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dok, n * sizeof(int)) == cudaSuccess);
  cudaMemcpy(dx, xs.data(), 3 * n * sizeof(float), cudaMemcpyHostToDevice);
  cudaMemcpy(dxn, xns.data(), 3 * n * sizeof(float), cudaMemcpyHostToDevice);
  cudaMemcpy(du, us.data(), n * sizeof(float), cudaMemcpyHostToDevice);
  feedback_kernel<<<(n + 127) / 128, 128>>>(fbf, dx, dxn, du, n, dk, de, dit, dok);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  std::vector<float> k(n), e(n);
  std::vector<int> it(n), ok(n);
  cudaMemcpy(k.data(), dk, n * sizeof(float), cudaMemcpyDeviceToHost);
  cudaMemcpy(e.data(), de, n * sizeof(float), cudaMemcpyDeviceToHost);
  cudaMemcpy(it.data(), dit, n * sizeof(int), cudaMemcpyDeviceToHost);
  cudaMemcpy(ok.data(), dok, n * sizeof(int), cudaMemcpyDeviceToHost);
  for (auto* p : {dx, dxn, du, dk, de}) cudaFree(p);
  cudaFree(dit);
  cudaFree(dok);

  double worst_e = 0, worst_k = 0;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3f x(xs[3 * i], xs[3 * i + 1], xs[3 * i + 2]), xn(xns[3 * i], xns[3 * i + 1], xns[3 * i + 2]);
    const Eigen::Matrix<float, 1, 1> u(us[i]);
    const auto rf = fbf.compute(x, xn, u);
    const auto rd = fbd.compute(x.cast<double>(), xn.cast<double>(), u.cast<double>());
    REQUIRE(ok[i] == 1);
    REQUIRE(rd.valid);
    worst_e = std::max(worst_e, std::abs(double(e[i]) - rd.energy) / std::max(1e-6, rd.energy));
    worst_k = std::max(worst_k, std::abs(double(k[i]) - rd.k(0)) / (1 + std::abs(rd.k(0))));
    // same float code on host and device: same iteration count except for FMA-level differences
    REQUIRE(std::abs(it[i] - rf.geodesic_iterations) <= 1);
  }
  INFO("worst relative energy error " << worst_e << ", worst k error " << worst_k);
  REQUIRE(worst_e < 1e-4);
  REQUIRE(worst_k < 1e-3);
  WARN("GPU vs double host: energy rel err " << worst_e << ", k err " << worst_k);
}
