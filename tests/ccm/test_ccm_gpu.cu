// The CCM evaluation path on the GPU: the same CcmFeedback (float) evaluated in a kernel, one thread
// per (x, x_nom) pair, agrees with the double-precision host evaluation on Manchester-3 with the
// committed certified metric (geodesic energy and feedback to float accuracy).
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <random>
#include <vector>

#include "ccmkit/ccm/ccm_feedback.hpp"
#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/systems/systems.hpp"

using namespace ccmkit;

namespace {

constexpr int kTerms = 16;
using FeedbackF = ccm::CcmFeedback<Manchester3<float>, kTerms>;
using FeedbackD = ccm::CcmFeedback<Manchester3<double>, kTerms>;

__global__ void feedback_kernel(FeedbackF fb, const float* x, const float* xn, int n, float* k_out, float* e_out,
                                int* it_out) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  Vec<float, 3> xi, xni;
  for (int j = 0; j < 3; ++j) {
    xi(j) = x[3 * i + j];
    xni(j) = xn[3 * i + j];
  }
  FeedbackF::Result r;
  FeedbackF::Geodesic g;
  fb.evaluate(xi, xni, Vec<float, 1>::Zero(), nullptr, r, g);
  k_out[i] = r.k(0);
  e_out[i] = r.energy;
  it_out[i] = r.geodesic_iterations;
}

#define CUDA_REQUIRE(expr) REQUIRE((expr) == cudaSuccess)

}  // namespace

TEST_CASE("CCM feedback in a CUDA kernel matches the host evaluation", "[ccm][gpu]") {
  const auto data = ccm::load_metric_file(CCMKIT_SOURCE_DIR "/offline/metrics/manchester3.json",
                                          ccm::signature_of<Manchester3<double>>());
  const auto metric_d = ccm::to_polynomial_metric<double, 3, kTerms>(data);
  const auto metric_f = ccm::to_polynomial_metric<float, 3, kTerms>(data);
  ccm::CcmFeedbackSettings settings;
  settings.saturate = false;
  ccm::GeodesicSettings gs;
  const FeedbackD fb_d(Manchester3<double>{}, metric_d, gs, settings);
  gs.tolerance = 1e-6;  // float: the solver floors the tolerance at 10 machine epsilon anyway
  const FeedbackF fb_f(Manchester3<float>{}, metric_f, gs, settings);

  const int n = 512;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> U(-1.5, 1.5);
  std::vector<float> x(3 * n), xn(3 * n);
  for (int i = 0; i < 3 * n; ++i) {
    xn[std::size_t(i)] = float(U(rng));
    x[std::size_t(i)] = xn[std::size_t(i)] + float(0.3 * U(rng));
  }
  float *dx, *dxn, *dk, *de;
  int* dit;
  CUDA_REQUIRE(cudaMalloc(&dx, sizeof(float) * 3 * n));
  CUDA_REQUIRE(cudaMalloc(&dxn, sizeof(float) * 3 * n));
  CUDA_REQUIRE(cudaMalloc(&dk, sizeof(float) * n));
  CUDA_REQUIRE(cudaMalloc(&de, sizeof(float) * n));
  CUDA_REQUIRE(cudaMalloc(&dit, sizeof(int) * n));
  CUDA_REQUIRE(cudaMemcpy(dx, x.data(), sizeof(float) * 3 * n, cudaMemcpyHostToDevice));
  CUDA_REQUIRE(cudaMemcpy(dxn, xn.data(), sizeof(float) * 3 * n, cudaMemcpyHostToDevice));
  feedback_kernel<<<(n + 127) / 128, 128>>>(fb_f, dx, dxn, n, dk, de, dit);
  CUDA_REQUIRE(cudaGetLastError());
  CUDA_REQUIRE(cudaDeviceSynchronize());
  std::vector<float> k(n), e(n);
  std::vector<int> it(n);
  CUDA_REQUIRE(cudaMemcpy(k.data(), dk, sizeof(float) * n, cudaMemcpyDeviceToHost));
  CUDA_REQUIRE(cudaMemcpy(e.data(), de, sizeof(float) * n, cudaMemcpyDeviceToHost));
  CUDA_REQUIRE(cudaMemcpy(it.data(), dit, sizeof(int) * n, cudaMemcpyDeviceToHost));
  cudaFree(dx);
  cudaFree(dxn);
  cudaFree(dk);
  cudaFree(de);
  cudaFree(dit);

  double worst_e = 0, worst_k = 0;
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d xi, xni;
    for (int j = 0; j < 3; ++j) {
      xi(j) = x[std::size_t(3 * i + j)];
      xni(j) = xn[std::size_t(3 * i + j)];
    }
    const auto r = fb_d.compute(xi, xni, Eigen::Matrix<double, 1, 1>::Zero());
    REQUIRE(r.valid);
    worst_e = std::max(worst_e, std::abs(double(e[std::size_t(i)]) - r.energy) / std::max(1e-3, r.energy));
    worst_k = std::max(worst_k, std::abs(double(k[std::size_t(i)]) - r.k(0)) / std::max(1.0, std::abs(r.k(0))));
    CHECK(it[std::size_t(i)] >= 0);
  }
  INFO("worst relative energy error " << worst_e << ", worst feedback error " << worst_k);
  CHECK(worst_e < 1e-3);
  CHECK(worst_k < 1e-2);
}
