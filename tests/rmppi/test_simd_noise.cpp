// The batched (SIMD) noise of simd_noise.hpp against the scalar reference of philox.hpp: the Philox
// words of every lane are bit-identical to the scalar counter of that sample, and the lanes'
// normals equal standard_normal<Vec<float, NU>>() to float rounding, for random keys, iterations,
// streams, samples and times, channel counts 1..6 (one and two Philox blocks). This TU is built twice:
// test_simd_noise for the x86-64 baseline (SSE2, 4 lanes) and test_simd_noise_avx2 for AVX2 (8 lanes,
// the lanes of the batched executor under CCMKIT_SIMD_AVX2).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <random>

#include "ccmkit/rmppi/simd_noise.hpp"
#include "ccmkit/systems/config.hpp"

using namespace ccmkit;
using namespace ccmkit::rmppi;

namespace {
using Lanes = NoiseLanes<>;
constexpr int W = Lanes::kWidth;

template <int NU>
double worst_normal_error(const NoiseKey& key, int first_sample, int t) {
  Lanes::F32 z[NU];
  standard_normal_lanes<NU>(key, first_sample, t, z);
  alignas(64) float lanes[NU][W];
  for (int i = 0; i < NU; ++i) z[i].store_aligned(lanes[i]);
  double worst = 0;
  for (int j = 0; j < W; ++j) {
    const Vec<float, NU> ref = standard_normal<Vec<float, NU>>(key, first_sample + j, t);
    for (int i = 0; i < NU; ++i)
      worst = std::max(worst, double(std::abs(ref(i) - lanes[i][j])) / (1.0 + std::abs(double(ref(i)))));
  }
  return worst;
}
}  // namespace

TEST_CASE("SIMD Philox lanes are bit-identical to the scalar counters", "[rmppi][simd]") {
  std::mt19937_64 rng(2024);
  using U = Lanes::U32;
  int mismatches = 0;
  for (int trial = 0; trial < 2000; ++trial) {
    const auto k0 = static_cast<std::uint32_t>(rng()), k1 = static_cast<std::uint32_t>(rng());
    std::uint32_t words[4][W];
    alignas(64) std::uint32_t c[4][W];
    for (int w = 0; w < 4; ++w)
      for (int j = 0; j < W; ++j) c[w][j] = static_cast<std::uint32_t>(rng());  // any counters, high bits too
    const PhiloxBlock<U> ctr{{U::load_aligned(c[0]), U::load_aligned(c[1]), U::load_aligned(c[2]), U::load_aligned(c[3])}};
    const PhiloxBlock<U> r = philox4x32_10(ctr, U(k0), U(k1));
    for (int w = 0; w < 4; ++w) r.v[w].store_unaligned(words[w]);
    for (int j = 0; j < W; ++j) {
      const Philox4x32 s = philox4x32_10(Philox4x32{{c[0][j], c[1][j], c[2][j], c[3][j]}}, k0, k1);
      for (int w = 0; w < 4; ++w) mismatches += s.v[w] != words[w][j];
    }
  }
  CHECK(mismatches == 0);
  // The known answer of the reference (philox.hpp's test) through the lanes.
  const PhiloxBlock<U> z{{U(0u), U(0u), U(0u), U(0u)}};
  std::uint32_t w0[W];
  philox4x32_10(z, U(0u), U(0u)).v[0].store_unaligned(w0);
  CHECK(w0[W - 1] == philox4x32_10(Philox4x32{{0u, 0u, 0u, 0u}}, 0u, 0u).v[0]);
}

TEST_CASE("SIMD normals equal the scalar standard_normal to float rounding", "[rmppi][simd]") {
  std::mt19937_64 rng(7);
  double worst = 0;
  for (int trial = 0; trial < 400; ++trial) {
    NoiseKey key;
    key.seed = rng();
    key.iteration = static_cast<std::uint32_t>(rng());
    key.stream = static_cast<std::uint32_t>(rng() % 2);
    const int first = static_cast<int>(rng() % 100000), t = static_cast<int>(rng() % 200);
    worst = std::max({worst, worst_normal_error<1>(key, first, t), worst_normal_error<2>(key, first, t),
                      worst_normal_error<3>(key, first, t), worst_normal_error<4>(key, first, t),
                      worst_normal_error<6>(key, first, t)});
  }
  INFO("worst |z_simd - z_scalar| / (1 + |z|) = " << worst << " on " << W << " lanes");
  CHECK(worst < 2e-6);
}

TEST_CASE("two steps per Philox evaluation give the values of two single-step draws", "[rmppi][simd]") {
  // standard_normal_lanes_2steps runs the rounds of steps t and t + 1 interleaved (LanePair): the
  // same counters, so bit-identical words and normals.
  std::mt19937_64 rng(11);
  int mismatches = 0;
  for (int trial = 0; trial < 300; ++trial) {
    NoiseKey key;
    key.seed = rng();
    key.iteration = static_cast<std::uint32_t>(rng());
    key.stream = static_cast<std::uint32_t>(rng() % 2);
    const int first = static_cast<int>(rng() % 100000), t = static_cast<int>(rng() % 200);
    Lanes::F32 a0[5], a1[5], b0[5], b1[5];
    standard_normal_lanes<5>(key, first, t, a0);
    standard_normal_lanes<5>(key, first, t + 1, a1);
    standard_normal_lanes_2steps<5>(key, first, t, b0, b1);
    for (int i = 0; i < 5; ++i) {
      alignas(64) float x[W], y[W], u[W], v[W];
      a0[i].store_aligned(x);
      b0[i].store_aligned(y);
      a1[i].store_aligned(u);
      b1[i].store_aligned(v);
      for (int j = 0; j < W; ++j) mismatches += (x[j] != y[j]) + (u[j] != v[j]);
    }
  }
  CHECK(mismatches == 0);
}

TEST_CASE("the lanes' log and sin/cos of Box-Muller agree with double references on their domains", "[rmppi][simd]") {
  // log_open01_lanes on the uniforms of uniform_open01 (every 24-bit value is reachable: here random
  // ones and both ends); sincos_2pi_lanes on the same u (the angle 2 pi u).
  std::mt19937 rng(3);
  double worst_log = 0, worst_trig = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    alignas(64) float u[W], l[W], s[W], c[W];
    for (int j = 0; j < W; ++j) u[j] = (static_cast<float>(rng() >> 8) + 0.5f) * 5.9604644775390625e-08f;
    if (trial == 0) {
      u[0] = 0.5f * 5.9604644775390625e-08f;               // the smallest uniform
      u[1] = (16777215.0f + 0.5f) * 5.9604644775390625e-08f;  // the largest, just below 1
    }
    const Lanes::F32 uf = Lanes::F32::load_aligned(u);
    log_open01_lanes<xsimd::default_arch>(uf).store_aligned(l);
    Lanes::F32 sb, cb;
    sincos_2pi_lanes<xsimd::default_arch>(uf, sb, cb);
    sb.store_aligned(s);
    cb.store_aligned(c);
    for (int j = 0; j < W; ++j) {
      const double ld = std::log(double(u[j]));
      worst_log = std::max(worst_log, std::abs(l[j] - ld) / std::abs(ld));
      const double th = 6.283185307179586 * double(u[j]);
      worst_trig = std::max({worst_trig, std::abs(s[j] - std::sin(th)), std::abs(c[j] - std::cos(th))});
    }
  }
  INFO("log: worst relative error " << worst_log << "; sin/cos: worst absolute error " << worst_trig);
  CHECK(worst_log < 2e-7);
  CHECK(worst_trig < 2e-7);
}
