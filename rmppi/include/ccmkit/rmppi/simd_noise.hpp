#pragma once
// The sampler's noise for a block of samples at once (one sample per SIMD lane): the same Philox
// rounds (philox.hpp, PhiloxBlock<L> with L a batch of uint32) and the same Box-Muller transform as
// the scalar reference standard_normal(), evaluated W = batch size samples at a time with xsimd
// (Debian libxsimd-dev, header-only). Lane j of a block holds sample (first_sample + j), so the
// uniforms are bit-identical to the scalar path's; the normals agree to float rounding. The
// transform's log and sin/cos are evaluated on their known domains (u in (0, 1), angle 2 pi u) by
// log_open01_lanes and sincos_2pi_lanes, without a general log's special cases or a general range
// reduction (7 % of a batched differential-drive iteration, docs/benchmarks.md); both agree with
// double-precision references to 1.1e-7 (tests/rmppi/test_simd_noise.cpp).
//
// Architectures: SSE2 (4 lanes, the x86-64 baseline every build has) and AVX2 (8 lanes, when the
// translation unit is compiled with -mavx2); the 32 x 32 -> 64-bit products Philox needs are
// _mm_mul_epu32 / _mm256_mul_epu32 on the even and odd lanes. Host code only.

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include <xsimd/xsimd.hpp>

#include "ccmkit/rmppi/lane_pair.hpp"
#include "ccmkit/rmppi/philox.hpp"

namespace ccmkit::rmppi {

template <class A>
struct PhiloxLane<xsimd::batch<std::uint32_t, A>> {
  using B = xsimd::batch<std::uint32_t, A>;
  /// a: the same value in every lane (Philox's round constants); b: any lanes.
  static void mulhilo(const B& a, const B& b, B& hi, B& lo) {
#if defined(__AVX2__)
    if constexpr (std::is_base_of_v<xsimd::avx2, A>) {
      const __m256i va = a, vb = b;
      const __m256i even = _mm256_mul_epu32(va, vb);  // lanes 0, 2, 4, 6 as 64-bit products
      // Philox's first operand is a broadcast round constant (its odd lanes equal its even ones),
      // so only b needs shifting for lanes 1, 3, 5, 7 (philox4x32_10 calls mulhilo(kM, v)).
      const __m256i odd = _mm256_mul_epu32(va, _mm256_srli_epi64(vb, 32));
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
      const __m128i odd = _mm_mul_epu32(va, _mm_srli_epi64(vb, 32));  // lanes 1, 3 (a broadcast, as above)
      const __m128i mask_lo = _mm_set_epi32(0, -1, 0, -1);
      lo = B(_mm_or_si128(_mm_and_si128(even, mask_lo), _mm_slli_epi64(odd, 32)));
      hi = B(_mm_or_si128(_mm_srli_epi64(even, 32), _mm_andnot_si128(mask_lo, odd)));
    }
  }
};

/// philox4x32_10 on `LanePair<B>` (lane_pair.hpp) runs two counters' rounds interleaved, which
/// hides the latency of the multiply-blend-xor chain of one (27 % faster than one after the other
/// on the AMD EPYC of docs/benchmarks.md; four at once spill registers).
template <class B>
struct PhiloxLane<LanePair<B>> {
  static void mulhilo(const LanePair<B>& a, const LanePair<B>& b, LanePair<B>& hi, LanePair<B>& lo) {
    PhiloxLane<B>::mulhilo(a.a, b.a, hi.a, lo.a);
    PhiloxLane<B>::mulhilo(a.b, b.b, hi.b, lo.b);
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

/// log(u) for u in (0, 1) (a uniform of uniform_open01_lanes: normal, positive, below 1), without
/// the special cases of a general log: u = m 2^e with m in [sqrt(1/2), sqrt(2)), log(u) = e log 2 +
/// log(m), log(m) by the Cephes logf polynomial (about 1 ulp).
template <class A>
inline xsimd::batch<float, A> log_open01_lanes(const xsimd::batch<float, A>& u) {
  using F = xsimd::batch<float, A>;
  using I = xsimd::batch<std::int32_t, A>;
  const I bits = xsimd::bitwise_cast<I>(u);
  I e = (bits >> 23) - I(126);                                         // u = m 2^e, m in [0.5, 1)
  F m = xsimd::bitwise_cast<F>((bits & I(0x007fffff)) | I(0x3f000000));  // [0.5, 1)
  const auto small = m < F(0.70710678118654752f);
  const F x = xsimd::select(small, m + m, m) - F(1.0f);                // m in [sqrt(1/2), sqrt(2)), minus 1
  const F ef = xsimd::batch_cast<float>(e) - xsimd::select(small, F(1.0f), F(0.0f));
  const F z = x * x;
  F y = F(7.0376836292e-2f);
  y = y * x - F(1.1514610310e-1f);
  y = y * x + F(1.1676998740e-1f);
  y = y * x - F(1.2420140846e-1f);
  y = y * x + F(1.4249322787e-1f);
  y = y * x - F(1.6668057665e-1f);
  y = y * x + F(2.0000714765e-1f);
  y = y * x - F(2.4999993993e-1f);
  y = y * x + F(3.3333331174e-1f);
  y = y * x * z;
  y = y + F(-2.12194440e-4f) * ef;
  y = y - F(0.5f) * z;
  return (x + y) + F(0.693359375f) * ef;
}

/// sin(2 pi u), cos(2 pi u) for u in [0, 1): the quadrant is read off 4u directly (no general range
/// reduction), r = (4u - q) pi/2 in [-pi/4, pi/4], Cephes sinf/cosf polynomials on r.
template <class A>
inline void sincos_2pi_lanes(const xsimd::batch<float, A>& u, xsimd::batch<float, A>& s, xsimd::batch<float, A>& c) {
  using F = xsimd::batch<float, A>;
  const F u4 = u * F(4.0f);
  const F q = xsimd::nearbyint(u4);
  const F r = (u4 - q) * F(1.5707963267948966f);
  const F z = r * r;
  F ps = F(-1.9515295891e-4f);
  ps = ps * z + F(8.3321608736e-3f);
  ps = ps * z - F(1.6666654611e-1f);
  const F sr = r + r * z * ps;
  F pc = F(2.443315711809948e-5f);
  pc = pc * z - F(1.388731625493765e-3f);
  pc = pc * z + F(4.166664568298827e-2f);
  const F cr = F(1.0f) - F(0.5f) * z + z * z * pc;
  const F qm = q - F(4.0f) * xsimd::floor(q * F(0.25f));  // the quadrant, 0..3 (q = 4 is 0)
  const auto odd = (qm == F(1.0f)) | (qm == F(3.0f));
  const F sb = xsimd::select(odd, cr, sr), cb = xsimd::select(odd, sr, cr);
  s = xsimd::select(qm >= F(2.0f), F(-sb), sb);
  c = xsimd::select((qm == F(1.0f)) | (qm == F(2.0f)), F(-cb), cb);
}

/// normals4<float> per lane: Box-Muller on (v0, v1) and (v2, v3); pairs beyond `count` are skipped.
template <class A>
inline void normals4_lanes(const PhiloxBlock<xsimd::batch<std::uint32_t, A>>& r, xsimd::batch<float, A> out[4],
                           int count = 4) {
  for (int p = 0; 2 * p < count; ++p) {
    const auto u1 = uniform_open01_lanes<A>(r.v[2 * p]);
    const auto u2 = uniform_open01_lanes<A>(r.v[2 * p + 1]);
    const auto rad = xsimd::sqrt(-2.0f * log_open01_lanes<A>(u1));
    xsimd::batch<float, A> sn, cs;
    sincos_2pi_lanes<A>(u2, sn, cs);
    out[2 * p] = rad * cs;
    out[2 * p + 1] = rad * sn;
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

/// standard_normal_lanes for the two steps t and t + 1 at once (z0: step t, z1: step t + 1; the same
/// values as two calls), with their Philox rounds and Box-Muller transforms interleaved.
template <int NU, class A = xsimd::default_arch>
inline void standard_normal_lanes_2steps(const NoiseKey& key, int first_sample, int t, xsimd::batch<float, A> z0[NU],
                                         xsimd::batch<float, A> z1[NU]) {
  using U32 = xsimd::batch<std::uint32_t, A>;
  using P = LanePair<U32>;
  const P k0(static_cast<std::uint32_t>(key.seed)), k1(static_cast<std::uint32_t>(key.seed >> 32));
  alignas(64) std::uint32_t lane_samples[U32::size];
  for (std::size_t j = 0; j < U32::size; ++j) lane_samples[j] = static_cast<std::uint32_t>(first_sample) + std::uint32_t(j);
  const U32 samples = U32::load_aligned(lane_samples);
  for (int block = 0; 4 * block < NU; ++block) {
    const PhiloxBlock<P> ctr{{P(U32(static_cast<std::uint32_t>(t)), U32(static_cast<std::uint32_t>(t + 1))), P(samples, samples),
                              P(key.iteration), P((key.stream << 16) | static_cast<std::uint32_t>(block))}};
    const PhiloxBlock<P> r = philox4x32_10(ctr, k0, k1);
    const PhiloxBlock<U32> ra{{r.v[0].a, r.v[1].a, r.v[2].a, r.v[3].a}}, rb{{r.v[0].b, r.v[1].b, r.v[2].b, r.v[3].b}};
    xsimd::batch<float, A> ga[4], gb[4];
    const int count = NU - 4 * block < 4 ? NU - 4 * block : 4;
    normals4_lanes<A>(ra, ga, count);
    normals4_lanes<A>(rb, gb, count);
    for (int j = 0; j < count; ++j) {
      z0[4 * block + j] = ga[j];
      z1[4 * block + j] = gb[j];
    }
  }
}

}  // namespace ccmkit::rmppi
