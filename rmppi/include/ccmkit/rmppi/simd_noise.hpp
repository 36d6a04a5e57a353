#pragma once
// The sampler's noise for a block of samples at once (one sample per SIMD lane): the same Philox
// rounds (philox.hpp, PhiloxBlock<L> with L a batch of uint32) and the same Box-Muller transform as
// the scalar reference standard_normal(), evaluated W = batch size samples at a time with xsimd
// (Debian libxsimd-dev, header-only). Lane j of a block holds sample (first_sample + j), so the
// uniforms are bit-identical to the scalar path's; the normals agree to float rounding (xsimd's
// log and sincos against libm's).
//
// Architectures: SSE2 (4 lanes, the x86-64 baseline every build has) and AVX2 (8 lanes, when the
// translation unit is compiled with -mavx2); the 32 x 32 -> 64-bit products Philox needs are
// _mm_mul_epu32 / _mm256_mul_epu32 on the even and odd lanes. Host code only.

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include <xsimd/xsimd.hpp>

#include "ccmkit/rmppi/philox.hpp"

namespace ccmkit::rmppi {

template <class A>
struct PhiloxLane<xsimd::batch<std::uint32_t, A>> {
  using B = xsimd::batch<std::uint32_t, A>;
  static void mulhilo(const B& a, const B& b, B& hi, B& lo) {
#if defined(__AVX2__)
    if constexpr (std::is_base_of_v<xsimd::avx2, A>) {
      const __m256i va = a, vb = b;
      const __m256i even = _mm256_mul_epu32(va, vb);  // lanes 0, 2, 4, 6 as 64-bit products
      const __m256i odd = _mm256_mul_epu32(_mm256_srli_epi64(va, 32), _mm256_srli_epi64(vb, 32));
      lo = B(_mm256_blend_epi32(even, _mm256_slli_epi64(odd, 32), 0xAA));
      hi = B(_mm256_blend_epi32(_mm256_srli_epi64(even, 32), odd, 0xAA));
      return;
    }
#endif
    static_assert(std::is_base_of_v<xsimd::avx2, A> ||
                      (std::is_base_of_v<xsimd::sse2, A> && !std::is_base_of_v<xsimd::avx, A>),
                  "simd_noise.hpp: SSE2 or AVX2 lanes only");
    if constexpr (!std::is_base_of_v<xsimd::avx, A>) {
      const __m128i va = a, vb = b;
      const __m128i even = _mm_mul_epu32(va, vb);  // lanes 0, 2
      const __m128i odd = _mm_mul_epu32(_mm_srli_epi64(va, 32), _mm_srli_epi64(vb, 32));  // lanes 1, 3
      const __m128i mask_lo = _mm_set_epi32(0, -1, 0, -1);
      lo = B(_mm_or_si128(_mm_and_si128(even, mask_lo), _mm_slli_epi64(odd, 32)));
      hi = B(_mm_or_si128(_mm_srli_epi64(even, 32), _mm_andnot_si128(mask_lo, odd)));
    }
  }
};

/// The batch of uint32 lanes and of float lanes of architecture A (default: the best the
/// translation unit is compiled for).
template <class A = xsimd::default_arch>
struct NoiseLanes {
  using U32 = xsimd::batch<std::uint32_t, A>;
  using F32 = xsimd::batch<float, A>;
  static constexpr int kWidth = static_cast<int>(U32::size);
};

/// uniform_open01<float> per lane: (x >> 8 + 1/2) 2^-24 (24 bits, exact in float).
template <class A>
inline xsimd::batch<float, A> uniform_open01_lanes(const xsimd::batch<std::uint32_t, A>& x) {
  const auto top = xsimd::bitwise_cast<xsimd::batch<std::int32_t, A>>(x >> 8);  // < 2^24: exact
  return (xsimd::batch_cast<float>(top) + 0.5f) * 5.9604644775390625e-08f;
}

/// normals4<float> per lane: Box-Muller on (v0, v1) and (v2, v3); pairs beyond `count` are skipped.
template <class A>
inline void normals4_lanes(const PhiloxBlock<xsimd::batch<std::uint32_t, A>>& r, xsimd::batch<float, A> out[4],
                           int count = 4) {
  constexpr float kTwoPi = 6.283185307179586f;
  for (int p = 0; 2 * p < count; ++p) {
    const auto u1 = uniform_open01_lanes<A>(r.v[2 * p]);
    const auto u2 = uniform_open01_lanes<A>(r.v[2 * p + 1]);
    const auto rad = xsimd::sqrt(-2.0f * xsimd::log(u1));
    const auto sc = xsimd::sincos(kTwoPi * u2);
    out[2 * p] = rad * sc.second;
    out[2 * p + 1] = rad * sc.first;
  }
}

/// standard_normal<Vec<float, NU>>(key, first_sample + j, t) for the W lanes j: z[i] lane j is
/// channel i of sample first_sample + j (the counter layout of philox.hpp).
template <int NU, class A = xsimd::default_arch>
inline void standard_normal_lanes(const NoiseKey& key, int first_sample, int t, xsimd::batch<float, A> z[NU]) {
  using U32 = xsimd::batch<std::uint32_t, A>;
  const U32 k0(static_cast<std::uint32_t>(key.seed)), k1(static_cast<std::uint32_t>(key.seed >> 32));
  alignas(64) std::uint32_t lane_samples[U32::size];
  for (std::size_t j = 0; j < U32::size; ++j) lane_samples[j] = static_cast<std::uint32_t>(first_sample) + std::uint32_t(j);
  const U32 samples = U32::load_aligned(lane_samples);
  for (int block = 0; 4 * block < NU; ++block) {
    const PhiloxBlock<U32> ctr{{U32(static_cast<std::uint32_t>(t)), samples, U32(key.iteration),
                                U32((key.stream << 16) | static_cast<std::uint32_t>(block))}};
    xsimd::batch<float, A> g[4];
    const int count = NU - 4 * block < 4 ? NU - 4 * block : 4;
    normals4_lanes<A>(philox4x32_10(ctr, k0, k1), g, count);
    for (int j = 0; j < count; ++j) z[4 * block + j] = g[j];
  }
}

}  // namespace ccmkit::rmppi
