#pragma once
// SIMD batches as the scalar of the CCMKIT_HD models, costs and feedback laws (host code only):
// S = xsimd::batch<float, A> holds one sample per lane, so DiffDriveModel<S>::step, CircleCost<S>
// and the rollouts of sampling.hpp advance W = S::size samples with the instructions that advance
// one. This header supplies what that needs:
//  - LaneOps<batch> (systems/lanes.hpp): masks are xsimd::batch_bool, indices batch<int32_t>,
//    where = xsimd::select, gathers for table look-ups;
//  - Eigen::NumTraits<batch>, so that Vec<S, N> and Mat<S, R, C> are Eigen matrices of batches
//    (Eigen does not vectorise them itself: every element operation is already a SIMD operation);
//  - LaneNoise<batch> (philox.hpp): standard_normal<Vec<S, N>>(key, first_sample, t) gives lane j
//    the noise of sample first_sample + j (simd_noise.hpp), the sample the scalar path would give it.
// The architecture is xsimd's default for the translation unit: AVX2 (8 lanes) when it is compiled
// with -mavx2 (CMake option CCMKIT_SIMD, docs/architecture.md), SSE2 (4 lanes) otherwise.

#include <cstdint>
#include <limits>
#include <type_traits>

#include <xsimd/xsimd.hpp>

#include "ccmkit/rmppi/lane_pair.hpp"
#include "ccmkit/rmppi/philox.hpp"
#include "ccmkit/rmppi/simd_noise.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit {

template <class A>
struct LaneOps<xsimd::batch<float, A>> {
  using B = xsimd::batch<float, A>;
  using Scalar = float;
  using Mask = xsimd::batch_bool<float, A>;
  using Index = xsimd::batch<std::int32_t, A>;
  static constexpr int kWidth = static_cast<int>(B::size);
  static B where(const Mask& m, const B& a, const B& b) { return xsimd::select(m, a, b); }
  static Index where_index(const Mask& m, const Index& a, const Index& b) {
    // (xsimd 8 has no batch_bool_cast: the mask's all-ones / zero lanes reinterpreted as int32.)
    const Index bits = xsimd::bitwise_cast<Index>(B(static_cast<typename B::register_type>(m)));
    return xsimd::select(bits != Index(0), a, b);
  }
  static Index where_index(const xsimd::batch_bool<std::int32_t, A>& m, const Index& a, const Index& b) {
    return xsimd::select(m, a, b);
  }
  static void sincos(const B& x, B& s, B& c) {
    const auto sc = xsimd::sincos(x);
    s = sc.first;
    c = sc.second;
  }
  static bool any(const Mask& m) { return xsimd::any(m); }
  static bool all(const Mask& m) { return xsimd::all(m); }
  static Index index(const B& x) { return xsimd::batch_cast<std::int32_t>(x); }  // truncates, as static_cast<int>
  static B gather(const float* p, const Index& i) {
#if defined(__AVX2__)
    // xsimd 8's float gather is an element-by-element loop; AVX2 has the instruction.
    if constexpr (std::is_base_of_v<xsimd::avx2, A>) return B(_mm256_i32gather_ps(p, i, 4));
#endif
    return B::gather(p, i);
  }
};

/// Pairs of float batches (lane_pair.hpp): lanes 0 .. W-1 in .a, W .. 2W-1 in .b.
template <class A>
struct LaneOps<rmppi::LanePair<xsimd::batch<float, A>>> {
  using B = xsimd::batch<float, A>;
  using P = rmppi::LanePair<B>;
  using Half = LaneOps<B>;
  using Scalar = float;
  using Mask = rmppi::LanePair<xsimd::batch_bool<float, A>>;
  using Index = rmppi::LanePair<xsimd::batch<std::int32_t, A>>;
  static constexpr int kWidth = 2 * Half::kWidth;
  static P where(const Mask& m, const P& a, const P& b) { return {Half::where(m.a, a.a, b.a), Half::where(m.b, a.b, b.b)}; }
  template <class M>
  static Index where_index(const M& m, const Index& a, const Index& b) {
    return {Half::where_index(m.a, a.a, b.a), Half::where_index(m.b, a.b, b.b)};
  }
  static bool any(const Mask& m) { return Half::any(m.a | m.b); }
  static bool all(const Mask& m) { return Half::all(m.a & m.b); }
  static Index index(const P& x) { return {Half::index(x.a), Half::index(x.b)}; }
  static P gather(const float* p, const Index& i) { return {Half::gather(p, i.a), Half::gather(p, i.b)}; }
  static void sincos(const P& x, P& s, P& c) {
    Half::sincos(x.a, s.a, c.a);
    Half::sincos(x.b, s.b, c.b);
  }
};

}  // namespace ccmkit

namespace Eigen {

/// Batches of floats as Eigen scalars (element-wise arithmetic only: no decompositions).
template <class A>
struct NumTraits<xsimd::batch<float, A>> {
  using B = xsimd::batch<float, A>;
  using Real = B;
  using NonInteger = B;
  using Nested = B;
  using Literal = B;
  enum { IsInteger = 0, IsSigned = 1, IsComplex = 0, RequireInitialization = 1, ReadCost = 1, AddCost = 1, MulCost = 1 };
  static B epsilon() { return B(std::numeric_limits<float>::epsilon()); }
  static B dummy_precision() { return B(1e-5f); }
  static B highest() { return B(std::numeric_limits<float>::max()); }
  static B lowest() { return B(std::numeric_limits<float>::lowest()); }
  static int digits10() { return std::numeric_limits<float>::digits10; }
};

/// Pairs of float batches as Eigen scalars (as above).
template <class A>
struct NumTraits<ccmkit::rmppi::LanePair<xsimd::batch<float, A>>> {
  using B = ccmkit::rmppi::LanePair<xsimd::batch<float, A>>;
  using Real = B;
  using NonInteger = B;
  using Nested = B;
  using Literal = B;
  enum { IsInteger = 0, IsSigned = 1, IsComplex = 0, RequireInitialization = 1, ReadCost = 1, AddCost = 1, MulCost = 1 };
  static B epsilon() { return B(std::numeric_limits<float>::epsilon()); }
  static B dummy_precision() { return B(1e-5f); }
  static B highest() { return B(std::numeric_limits<float>::max()); }
  static B lowest() { return B(std::numeric_limits<float>::lowest()); }
  static int digits10() { return std::numeric_limits<float>::digits10; }
};

}  // namespace Eigen

namespace ccmkit::rmppi {

template <class A>
struct LaneNoise<xsimd::batch<float, A>> {
  using B = xsimd::batch<float, A>;
  /// z ~ N(0, I_n) for samples first_sample .. first_sample + W - 1 (lane j = sample first_sample + j).
  template <class Vec>
  static Vec standard_normal(const NoiseKey& key, int first_sample, int t) {
    constexpr int n = Vec::RowsAtCompileTime;
    B z[n];
    standard_normal_lanes<n, A>(key, first_sample, t, z);
    Vec v;
    for (int i = 0; i < n; ++i) v(i) = z[i];
    return v;
  }
  /// The noise of steps t and t + 1 at once (the same values as two standard_normal calls).
  template <int NU>
  static void two_steps(const NoiseKey& key, int first_sample, int t, B z0[NU], B z1[NU]) {
    standard_normal_lanes_2steps<NU, A>(key, first_sample, t, z0, z1);
  }
};

template <class A>
struct LaneNoise<LanePair<xsimd::batch<float, A>>> {
  using B = xsimd::batch<float, A>;
  using P = LanePair<B>;
  template <class Vec>
  static Vec standard_normal(const NoiseKey& key, int first_sample, int t) {
    constexpr int n = Vec::RowsAtCompileTime;
    B za[n], zb[n];
    standard_normal_lanes<n, A>(key, first_sample, t, za);
    standard_normal_lanes<n, A>(key, first_sample + static_cast<int>(B::size), t, zb);
    Vec v;
    for (int i = 0; i < n; ++i) v(i) = P(za[i], zb[i]);
    return v;
  }
  template <int NU>
  static void two_steps(const NoiseKey& key, int first_sample, int t, P z0[NU], P z1[NU]) {
    B a0[NU], a1[NU], b0[NU], b1[NU];
    standard_normal_lanes_2steps<NU, A>(key, first_sample, t, a0, a1);
    standard_normal_lanes_2steps<NU, A>(key, first_sample + static_cast<int>(B::size), t, b0, b1);
    for (int i = 0; i < NU; ++i) {
      z0[i] = P(a0[i], b0[i]);
      z1[i] = P(a1[i], b1[i]);
    }
  }
};

/// Sum of the lanes.
template <class A>
inline float lane_sum(const xsimd::batch<float, A>& x) {
  return xsimd::hadd(x);
}
template <class A>
inline float lane_sum(const LanePair<xsimd::batch<float, A>>& x) {
  return xsimd::hadd(x.a + x.b);
}

}  // namespace ccmkit::rmppi
