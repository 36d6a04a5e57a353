// The sampler's noise per (sample, t): the scalar reference standard_normal<Vec<float, 2>>
// (philox.hpp, one Philox block and one Box-Muller pair per sample) against the batched lanes of
// simd_noise.hpp (the same Philox rounds on a batch of uint32, xsimd's log and sincos). Both write
// the noise of N samples x T steps, 2 channels, into a sample-major float buffer, as a rollout
// block would consume it. Reported: items_per_second = (sample, t) draws per second.
#include <benchmark/benchmark.h>

#include <cstdint>
#include <vector>

#include "ccmkit/rmppi/simd_noise.hpp"
#include "ccmkit/systems/config.hpp"

namespace {
using namespace ccmkit;
using namespace ccmkit::rmppi;

constexpr int kT = 100;

void BM_NoiseScalar(benchmark::State& state) {
  const int N = static_cast<int>(state.range(0));
  std::vector<float> out(static_cast<std::size_t>(N) * kT * 2);
  NoiseKey key{42, 3, 0};
  for (auto _ : state) {
    for (int n = 0; n < N; ++n)
      for (int t = 0; t < kT; ++t) {
        const Vec<float, 2> z = standard_normal<Vec<float, 2>>(key, n, t);
        out[(static_cast<std::size_t>(n) * kT + t) * 2] = z(0);
        out[(static_cast<std::size_t>(n) * kT + t) * 2 + 1] = z(1);
      }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    ++key.iteration;
  }
  state.SetItemsProcessed(state.iterations() * N * kT);  // items/s = (sample, t) draws per second
}

void BM_NoiseLanes(benchmark::State& state) {
  using L = NoiseLanes<>;
  const int N = static_cast<int>(state.range(0));
  std::vector<float> out(static_cast<std::size_t>(N) * kT * 2);
  NoiseKey key{42, 3, 0};
  alignas(64) float z0[L::kWidth], z1[L::kWidth];
  for (auto _ : state) {
    for (int n = 0; n < N; n += L::kWidth)
      for (int t = 0; t < kT; ++t) {
        L::F32 z[2];
        standard_normal_lanes<2>(key, n, t, z);
        z[0].store_aligned(z0);
        z[1].store_aligned(z1);
        for (int j = 0; j < L::kWidth; ++j) {
          out[(static_cast<std::size_t>(n + j) * kT + t) * 2] = z0[j];
          out[(static_cast<std::size_t>(n + j) * kT + t) * 2 + 1] = z1[j];
        }
      }
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
    ++key.iteration;
  }
  state.SetItemsProcessed(state.iterations() * N * kT);  // items/s = (sample, t) draws per second
  state.counters["lanes"] = L::kWidth;
}
}  // namespace

BENCHMARK(BM_NoiseScalar)->Arg(2048)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NoiseLanes)->Arg(2048)->Unit(benchmark::kMillisecond);
BENCHMARK_MAIN();
