// The racing models and costs are CCMKIT_HD code: the plant step, the network step, the cost map
// lookup and the robust cost evaluated in a kernel (float) agree with the host evaluation (float
// and double).
#include <catch2/catch.hpp>
#include <cuda_runtime.h>

#include <cmath>
#include <random>
#include <vector>

#include "ccmkit/racing/costs.hpp"
#include "ccmkit/racing/autorally_plant.hpp"
#include "ccmkit/racing/neural_car_model.hpp"

using namespace ccmkit;
using namespace ccmkit::racing;

namespace {

constexpr int kOut = 7 + 7 + 2;  // plant step, network step, map value, robust cost

__global__ void racing_kernel(AutorallyPlant<float> plant, NeuralCarModel<float> net, AutorallyRobustCost<float> cost,
                              const float* xs, const float* us, int n, float* out) {
  const int i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  Vec<float, 7> x;
  Vec<float, 2> u;
  for (int j = 0; j < 7; ++j) x(j) = xs[i * 7 + j];
  for (int j = 0; j < 2; ++j) u(j) = us[i * 2 + j];
  const Vec<float, 7> xp = plant.step(x, u);
  const Vec<float, 7> xn = net.step(x, u);
  float* o = out + i * kOut;
  for (int j = 0; j < 7; ++j) o[j] = xp(j);
  for (int j = 0; j < 7; ++j) o[7 + j] = xn(j);
  o[14] = cost.map(x(0), x(1));
  o[15] = cost.running(x, 3);
}

}  // namespace

TEST_CASE("racing plant, network and costs: GPU (float) matches CPU", "[racing][gpu]") {
  // A synthetic 64 x 48 map with a smooth pattern and x-direction tangents.
  const int nx = 64, ny = 48;
  std::vector<float> grid(nx * ny), tx(nx * ny, 1.0f), ty(nx * ny, 0.0f);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) grid[j * nx + i] = float(0.5 + 0.5 * std::sin(0.2 * i) * std::cos(0.15 * j));
  float *dgrid = nullptr, *dtx = nullptr, *dty = nullptr;
  REQUIRE(cudaMalloc(&dgrid, grid.size() * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dtx, tx.size() * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dty, ty.size() * sizeof(float)) == cudaSuccess);
  cudaMemcpy(dgrid, grid.data(), grid.size() * sizeof(float), cudaMemcpyHostToDevice);
  cudaMemcpy(dtx, tx.data(), tx.size() * sizeof(float), cudaMemcpyHostToDevice);
  cudaMemcpy(dty, ty.data(), ty.size() * sizeof(float), cudaMemcpyHostToDevice);
  CostMapView<float> host_map{grid.data(), tx.data(), ty.data(), nx, ny, -3.2f, -2.4f, 10.0f};
  CostMapView<float> dev_map = host_map;
  dev_map.data = dgrid;
  dev_map.tangent_x = dtx;
  dev_map.tangent_y = dty;
  const AutorallyRobustCost<float> host_cost{host_map, {}};
  const AutorallyRobustCost<float> dev_cost{dev_map, {}};

  NeuralCarModel<double> netd;
  std::mt19937_64 rng(4);
  std::normal_distribution<double> N(0.0, 0.4);
  auto fill = [&](auto& m) {
    for (int r = 0; r < m.rows(); ++r)
      for (int c = 0; c < m.cols(); ++c) m(r, c) = N(rng);
  };
  fill(netd.W1), fill(netd.b1), fill(netd.W2), fill(netd.b2), fill(netd.W3), fill(netd.b3);
  netd.input_scale << 0.1, 5, 1, 2, 0.5, 0.4;
  netd.output_scale << 1, 3, 2, 4;
  const NeuralCarModel<float> netf = netd.cast<float>();
  const AutorallyPlant<float> plantf;
  const AutorallyPlant<double> plantd;

  const int n = 1024;
  std::uniform_real_distribution<double> U(-1, 1);
  std::vector<float> xs(n * 7), us(n * 2);
  for (int i = 0; i < n; ++i) {
    const double v[7] = {3.0 * U(rng), 2.2 * U(rng), 3.0 * U(rng), 0.2 * U(rng), 6.0 + 5.0 * U(rng), 1.5 * U(rng), 2.0 * U(rng)};
    for (int j = 0; j < 7; ++j) xs[i * 7 + j] = float(v[j]);
    us[i * 2 + 0] = float(U(rng));
    us[i * 2 + 1] = float(0.8 * U(rng));
  }
  float *dx = nullptr, *du = nullptr, *dout = nullptr;
  REQUIRE(cudaMalloc(&dx, xs.size() * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&du, us.size() * sizeof(float)) == cudaSuccess);
  REQUIRE(cudaMalloc(&dout, std::size_t(n) * kOut * sizeof(float)) == cudaSuccess);
  cudaMemcpy(dx, xs.data(), xs.size() * sizeof(float), cudaMemcpyHostToDevice);
  cudaMemcpy(du, us.data(), us.size() * sizeof(float), cudaMemcpyHostToDevice);
  racing_kernel<<<(n + 127) / 128, 128>>>(plantf, netf, dev_cost, dx, du, n, dout);
  REQUIRE(cudaDeviceSynchronize() == cudaSuccess);
  std::vector<float> out(std::size_t(n) * kOut);
  cudaMemcpy(out.data(), dout, out.size() * sizeof(float), cudaMemcpyDeviceToHost);

  double worst_plant = 0, worst_net = 0, worst_map = 0, worst_cost = 0;
  for (int i = 0; i < n; ++i) {
    Vec<double, 7> x;
    Vec<double, 2> u;
    for (int j = 0; j < 7; ++j) x(j) = xs[i * 7 + j];
    for (int j = 0; j < 2; ++j) u(j) = us[i * 2 + j];
    const Vec<double, 7> xp = plantd.step(x, u), xn = netd.step(x, u);
    for (int j = 0; j < 7; ++j) {
      worst_plant = std::max(worst_plant, std::abs(out[i * kOut + j] - xp(j)) / (1.0 + std::abs(xp(j))));
      worst_net = std::max(worst_net, std::abs(out[i * kOut + 7 + j] - xn(j)) / (1.0 + std::abs(xn(j))));
    }
    const Vec<float, 7> xf = x.cast<float>();
    worst_map = std::max(worst_map, double(std::abs(out[i * kOut + 14] - host_map(xf(0), xf(1)))));
    const double c = host_cost.running(xf, 3);
    worst_cost = std::max(worst_cost, std::abs(out[i * kOut + 15] - c) / (1.0 + std::abs(c)));
  }
  INFO("worst relative errors: plant " << worst_plant << ", network " << worst_net << ", map " << worst_map << ", cost "
                                       << worst_cost);
  CHECK(worst_plant < 1e-4);
  CHECK(worst_net < 1e-4);
  CHECK(worst_map < 1e-5);
  CHECK(worst_cost < 1e-4);
  cudaFree(dx);
  cudaFree(du);
  cudaFree(dout);
  cudaFree(dgrid);
  cudaFree(dtx);
  cudaFree(dty);
}
