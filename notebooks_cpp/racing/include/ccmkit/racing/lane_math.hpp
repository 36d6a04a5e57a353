#pragma once
// The few math functions the racing models need beyond systems/lanes.hpp, for every lane type the
// models are written for (systems/lanes.hpp: one sample per scalar, float or double, host or device;
// or one sample per SIMD lane, the batched CPU executor's xsimd batches and rmppi::LanePair pairs of
// them). The generic versions call the scalar's own function by argument-dependent lookup
// (std:: for scalars, xsimd:: for batches); the LanePair overloads apply it to both halves
// (rmppi/lane_pair.hpp has sqrt, sin, cos, floor, exp, log, pow, abs but not atan, atan2, tanh).
// For scalars every function here is the std:: one or a plain ternary, so a model written with them
// computes bit-identical results to its former branchy scalar code.

#include <cmath>
#include <type_traits>

#include "ccmkit/systems/config.hpp"
#include "ccmkit/systems/lanes.hpp"

namespace ccmkit::rmppi {
template <class B>
struct LanePair;
}  // namespace ccmkit::rmppi

namespace ccmkit::racing {

template <class S>
CCMKIT_HD inline S car_atan(const S& x) {
  using std::atan;
  return atan(x);
}
template <class S>
CCMKIT_HD inline S car_atan2(const S& y, const S& x) {
  using std::atan2;
  return atan2(y, x);
}
template <class S>
CCMKIT_HD inline S car_tanh(const S& x) {
  using std::tanh;
  return tanh(x);
}
template <class B>
inline rmppi::LanePair<B> car_atan(const rmppi::LanePair<B>& x) {
  return {car_atan(x.a), car_atan(x.b)};
}
template <class B>
inline rmppi::LanePair<B> car_atan2(const rmppi::LanePair<B>& y, const rmppi::LanePair<B>& x) {
  return {car_atan2(y.a, x.a), car_atan2(y.b, x.b)};
}
template <class B>
inline rmppi::LanePair<B> car_tanh(const rmppi::LanePair<B>& x) {
  return {car_tanh(x.a), car_tanh(x.b)};
}

/// a > b ? a : b per lane (b where a is NaN, as the ternary).
template <class S>
CCMKIT_HD inline S car_max(const S& a, const S& b) {
  return where<S>(a > b, a, b);
}
/// a < b ? a : b per lane.
template <class S>
CCMKIT_HD inline S car_min(const S& a, const S& b) {
  return where<S>(a < b, a, b);
}
/// x >= 0 ? x : -x per lane.
template <class S>
CCMKIT_HD inline S car_abs(const S& x) {
  return where<S>(x >= S(0), x, S(-x));
}
/// lo <= x <= hi element-wise: Eigen's cwiseMax / cwiseMin for scalars (what the models always
/// used), the same comparisons per lane otherwise (Eigen's min/max do not exist for SIMD batches).
template <class S, int N>
CCMKIT_HD inline Vec<S, N> car_clamp(const Vec<S, N>& x, const Vec<S, N>& lo, const Vec<S, N>& hi) {
  if constexpr (std::is_arithmetic_v<S>) {
    return x.cwiseMax(lo).cwiseMin(hi);
  } else {
    Vec<S, N> r;
    for (int i = 0; i < N; ++i) r(i) = where<S>(x(i) < lo(i), lo(i), where<S>(x(i) > hi(i), hi(i), x(i)));
    return r;
  }
}

}  // namespace ccmkit::racing
