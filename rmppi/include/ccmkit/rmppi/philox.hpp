#pragma once
// Counter-based random numbers for the MPPI samplers: Philox4x32-10 (Salmon et al., "Parallel
// random numbers: as easy as 1, 2, 3", SC 2011), written as plain CCMKIT_HD code so that the CPU
// and the GPU back ends draw bit-identical uniforms for the same key and counter.
//
// Noise layout (the contract the GPU back end must reproduce for parity tests):
//   key     = (seed low 32 bits, seed high 32 bits)
//   counter = (t, sample, iteration low 32 bits, (stream << 16) | block)
// One counter gives 4 uint32 -> 4 standard normals (two Box-Muller pairs); `block` enumerates
// groups of 4 control channels, so any control dimension up to 4 * 65536 is covered.
// Streams: 0 = the main sampler (MPPI / Tube-MPPI / RMPPI AIS), 1 = RMPPI candidate sampling.

#include <cmath>
#include <cstdint>

#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit::rmppi {

/// One Philox block: four 32-bit words per lane. L = std::uint32_t is one counter (the CPU and GPU
/// reference); L = a SIMD batch of uint32 (simd_noise.hpp) is one counter per lane, with the same
/// rounds below.
template <class L>
struct PhiloxBlock {
  L v[4];
};
using Philox4x32 = PhiloxBlock<std::uint32_t>;

/// The lane operation Philox needs beyond + and ^: the 64-bit product of two 32-bit words, split
/// into its high and low halves. Specialised for SIMD lanes in simd_noise.hpp, which relies on the
/// first operand being a round constant (the same in every lane), as in philox4x32_10 below.
template <class L>
struct PhiloxLane;
template <>
struct PhiloxLane<std::uint32_t> {
  CCMKIT_HD static void mulhilo(std::uint32_t a, std::uint32_t b, std::uint32_t& hi, std::uint32_t& lo) {
    const std::uint64_t p = static_cast<std::uint64_t>(a) * static_cast<std::uint64_t>(b);
    hi = static_cast<std::uint32_t>(p >> 32);
    lo = static_cast<std::uint32_t>(p);
  }
};

/// Philox4x32 with 10 rounds: bijection of the 128-bit counter under a 64-bit key (per lane).
template <class L>
CCMKIT_HD inline PhiloxBlock<L> philox4x32_10(PhiloxBlock<L> ctr, L k0, L k1) {
  const L kM0(0xD2511F53u), kM1(0xCD9E8D57u);
  const L kW0(0x9E3779B9u), kW1(0xBB67AE85u);
  for (int round = 0; round < 10; ++round) {
    L hi0, lo0, hi1, lo1;
    PhiloxLane<L>::mulhilo(kM0, ctr.v[0], hi0, lo0);
    PhiloxLane<L>::mulhilo(kM1, ctr.v[2], hi1, lo1);
    const PhiloxBlock<L> next{{hi1 ^ ctr.v[1] ^ k0, lo1, hi0 ^ ctr.v[3] ^ k1, lo0}};
    ctr = next;
    k0 += kW0;
    k1 += kW1;
  }
  return ctr;
}

/// Uniform in the open interval (0, 1): (x + 1/2) 2^-32 in double; 24 bits in float so the
/// result cannot round to 1 (Box-Muller needs log(u) finite and u < 1 is harmless either way).
template <class S>
CCMKIT_HD inline S uniform_open01(std::uint32_t x) {
  if constexpr (sizeof(S) >= 8) {
    return (static_cast<S>(x) + S(0.5)) * S(2.3283064365386963e-10);  // 2^-32
  } else {
    return (static_cast<S>(x >> 8) + S(0.5)) * S(5.9604644775390625e-08);  // 2^-24
  }
}

/// Standard normals out[0..count-1] (count <= 4) from one Philox block: Box-Muller on (v0, v1)
/// gives out[0], out[1]; on (v2, v3) gives out[2], out[3]. Pairs that are not needed are skipped,
/// which does not change the values of the others.
template <class S>
CCMKIT_HD inline void normals4(const Philox4x32& r, S out[4], int count = 4) {
  using std::cos;
  using std::log;
  using std::sin;
  using std::sqrt;
  constexpr S kTwoPi = S(6.283185307179586);
  for (int p = 0; 2 * p < count; ++p) {
    const S u1 = uniform_open01<S>(r.v[2 * p]);
    const S u2 = uniform_open01<S>(r.v[2 * p + 1]);
    const S rad = sqrt(S(-2) * log(u1));
    out[2 * p] = rad * cos(kTwoPi * u2);
    out[2 * p + 1] = rad * sin(kTwoPi * u2);
  }
}

/// Key of one noise stream of one controller iteration.
struct NoiseKey {
  std::uint64_t seed = 0;
  std::uint32_t iteration = 0;
  std::uint32_t stream = 0;
};

/// The noise of a block of samples, one per lane, for lane scalars S (`lane_width<S> > 1`):
/// specialised in simd_lanes.hpp, where the lane types are defined.
template <class S>
struct LaneNoise;

/// z ~ N(0, I_n) for (sample, t) of the stream `key` (n = compile-time length of Vec). For a Vec of
/// SIMD lanes (lane_width > 1), lane j holds the noise of sample `sample + j` (LaneNoise).
template <class Vec>
CCMKIT_HD inline Vec standard_normal(const NoiseKey& key, int sample, int t) {
  using S = typename Vec::Scalar;
  constexpr int n = Vec::RowsAtCompileTime;
  if constexpr (lane_width<S> > 1) {
    return LaneNoise<S>::template standard_normal<Vec>(key, sample, t);
  } else {
    Vec z;
    const std::uint32_t k0 = static_cast<std::uint32_t>(key.seed);
    const std::uint32_t k1 = static_cast<std::uint32_t>(key.seed >> 32);
    for (int block = 0; 4 * block < n; ++block) {
      const Philox4x32 ctr{{static_cast<std::uint32_t>(t), static_cast<std::uint32_t>(sample), key.iteration,
                            (key.stream << 16) | static_cast<std::uint32_t>(block)}};
      S g[4];
      normals4<S>(philox4x32_10(ctr, k0, k1), g, n - 4 * block < 4 ? n - 4 * block : 4);
      for (int j = 0; j < 4 && 4 * block + j < n; ++j) z(4 * block + j) = g[j];
    }
    return z;
  }
}

}  // namespace ccmkit::rmppi
