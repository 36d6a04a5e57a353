#pragma once
// Lane operations: the vocabulary that lets one CCMKIT_HD model, cost or feedback law be evaluated
// for one sample (scalar S: float, double; the CPU reference and the GPU kernels) or for a block of
// samples at once (S a SIMD batch of floats, one sample per lane: the batched CPU executor,
// rmppi/simd_lanes.hpp). Code written against it has no data-dependent branch on S:
//   - comparisons of S give LaneMask<S> (bool for scalars), combined with & | ! (not && ||, which
//     do not exist for masks of every lane type);
//   - where(m, a, b) picks a where m holds, else b (the ternary operator of a scalar);
//   - lane_any / lane_all reduce a mask (a uniform branch that skips work no lane needs);
//   - lane_index(x) truncates towards zero to an integer index per lane, lane_gather(p, i) reads
//     p[i] per lane (table look-ups such as a cost map), and lane_scalar_t<S> is the element type
//     of S (float for a batch of floats): the type of such tables and of pointers into them.
// The scalar overloads here are exact: where(c, a, b) is `c ? a : b`, so a model rewritten with
// them computes bit-identical results for scalars. The math functions (sqrt, cos, exp, floor, pow)
// are called unqualified after `using std::...` and so resolve by argument-dependent lookup to the
// lane type's own (xsimd's for batches, CUDA's in device code).

#include <cmath>

#include "ccmkit/systems/config.hpp"

namespace ccmkit {

/// Per-lane-type operations. The primary template is the one-lane (scalar) case; rmppi/simd_lanes.hpp
/// specialises it for SIMD batches.
template <class S>
struct LaneOps {
  using Scalar = S;    ///< element type (lane_scalar_t)
  using Mask = bool;   ///< result of comparing two S
  using Index = int;   ///< an integer per lane
  static constexpr int kWidth = 1;
  CCMKIT_HD static S where(bool m, const S& a, const S& b) { return m ? a : b; }
  CCMKIT_HD static Index where_index(bool m, Index a, Index b) { return m ? a : b; }
  CCMKIT_HD static bool any(bool m) { return m; }
  CCMKIT_HD static bool all(bool m) { return m; }
  CCMKIT_HD static Index index(const S& x) { return static_cast<int>(x); }
  CCMKIT_HD static S gather(const Scalar* p, Index i) { return p[i]; }
  CCMKIT_HD static void sincos(const S& x, S& s, S& c) {
    using std::cos;
    using std::sin;
    s = sin(x);
    c = cos(x);
  }
};

template <class S>
using lane_scalar_t = typename LaneOps<S>::Scalar;
template <class S>
using LaneMask = typename LaneOps<S>::Mask;
template <class S>
using LaneIndex = typename LaneOps<S>::Index;
template <class S>
inline constexpr int lane_width = LaneOps<S>::kWidth;

/// a where m holds, else b (per lane).
template <class S>
CCMKIT_HD inline S where(const LaneMask<S>& m, const S& a, const S& b) {
  return LaneOps<S>::where(m, a, b);
}
/// Index lanes: a where m holds, else b (m: the mask of a comparison of S or of two `LaneIndex<S>`).
template <class S, class M>
CCMKIT_HD inline LaneIndex<S> where_index(const M& m, const LaneIndex<S>& a, const LaneIndex<S>& b) {
  return LaneOps<S>::where_index(m, a, b);
}
template <class S>
CCMKIT_HD inline bool lane_any(const LaneMask<S>& m) {
  return LaneOps<S>::any(m);
}
template <class S>
CCMKIT_HD inline bool lane_all(const LaneMask<S>& m) {
  return LaneOps<S>::all(m);
}
/// x truncated towards zero to an integer per lane (static_cast<int> for scalars).
template <class S>
CCMKIT_HD inline LaneIndex<S> lane_index(const S& x) {
  return LaneOps<S>::index(x);
}
/// p[i] per lane.
template <class S>
CCMKIT_HD inline S lane_gather(const lane_scalar_t<S>* p, const LaneIndex<S>& i) {
  return LaneOps<S>::gather(p, i);
}
/// s = sin(x), c = cos(x) per lane (one joint evaluation for SIMD lanes; sin and cos for scalars).
template <class S>
CCMKIT_HD inline void lane_sincos(const S& x, S& s, S& c) {
  LaneOps<S>::sincos(x, s, c);
}
/// |x| per lane.
template <class S>
CCMKIT_HD inline S lane_abs(const S& x) {
  return where<S>(x < S(0), S(-x), x);
}

}  // namespace ccmkit
