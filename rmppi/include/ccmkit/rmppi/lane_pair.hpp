#pragma once
// LanePair<B>: two SIMD batches used as one value of twice the width (host code only). Every
// operation is applied to both halves one after the other, so the CPU has two independent
// dependency chains to overlap: a rollout step of the differential drive (sin/cos, a square root,
// a cost-map read) is a long chain of dependent operations, and one 8-lane batch leaves most of
// the core's issue slots idle while it waits on them. The batched executor (batched.hpp) rolls out
// 16 samples per LanePair<batch<float>> for that reason; Philox (simd_noise.hpp) draws two time
// steps per LanePair<batch<uint32_t>>.
//
// Arithmetic, comparisons (giving LanePair of masks), bitwise and logical operators, and the math
// functions the models call unqualified (sqrt, sin, cos, floor, exp, log, pow, abs) are hidden
// friends, found by argument-dependent lookup as xsimd's are for a batch.

#include <cmath>
#include <cstddef>
#include <type_traits>

namespace ccmkit::rmppi {

template <class B>
struct LanePair {
  B a, b;  ///< lanes 0 .. W-1 and W .. 2W-1

  LanePair() = default;
  /// The same value in every lane (as B's own broadcast constructor), converted to the element type
  /// as a scalar S(x) would be.
  template <class T>
    requires(std::is_arithmetic_v<T>)
  LanePair(const T& x)  // NOLINT(google-explicit-constructor): a broadcast, as B's
      : a(static_cast<typename B::value_type>(x)), b(static_cast<typename B::value_type>(x)) {}
  LanePair(const B& x, const B& y) : a(x), b(y) {}

  static constexpr std::size_t size = 2 * B::size;

  template <class T>
  void store_aligned(T* p) const {
    a.store_aligned(p);
    b.store_aligned(p + B::size);
  }
  template <class T>
  static LanePair load_aligned(const T* p) {
    return {B::load_aligned(p), B::load_aligned(p + B::size)};
  }

#define CCMKIT_LANE_PAIR_BINARY(op)                                                          \
  friend auto operator op(const LanePair& x, const LanePair& y) {                            \
    return LanePair<decltype(x.a op y.a)>(x.a op y.a, x.b op y.b);                           \
  }
  CCMKIT_LANE_PAIR_BINARY(+)
  CCMKIT_LANE_PAIR_BINARY(-)
  CCMKIT_LANE_PAIR_BINARY(*)
  CCMKIT_LANE_PAIR_BINARY(/)
  CCMKIT_LANE_PAIR_BINARY(&)
  CCMKIT_LANE_PAIR_BINARY(|)
  CCMKIT_LANE_PAIR_BINARY(^)
  CCMKIT_LANE_PAIR_BINARY(<)
  CCMKIT_LANE_PAIR_BINARY(<=)
  CCMKIT_LANE_PAIR_BINARY(>)
  CCMKIT_LANE_PAIR_BINARY(>=)
  CCMKIT_LANE_PAIR_BINARY(==)
  CCMKIT_LANE_PAIR_BINARY(!=)
#undef CCMKIT_LANE_PAIR_BINARY

#define CCMKIT_LANE_PAIR_COMPOUND(op)                  \
  LanePair& operator op##=(const LanePair& y) {        \
    a op## = y.a;                                      \
    b op## = y.b;                                      \
    return *this;                                      \
  }
  CCMKIT_LANE_PAIR_COMPOUND(+)
  CCMKIT_LANE_PAIR_COMPOUND(-)
  CCMKIT_LANE_PAIR_COMPOUND(*)
  CCMKIT_LANE_PAIR_COMPOUND(/)
#undef CCMKIT_LANE_PAIR_COMPOUND

  friend LanePair operator-(const LanePair& x) { return {-x.a, -x.b}; }
  friend LanePair operator!(const LanePair& x) { return {!x.a, !x.b}; }

#define CCMKIT_LANE_PAIR_MATH1(fn)                                   \
  friend LanePair fn(const LanePair& x) {                            \
    using std::fn;                                                   \
    return {fn(x.a), fn(x.b)};                                       \
  }
  CCMKIT_LANE_PAIR_MATH1(sqrt)
  CCMKIT_LANE_PAIR_MATH1(sin)
  CCMKIT_LANE_PAIR_MATH1(cos)
  CCMKIT_LANE_PAIR_MATH1(floor)
  CCMKIT_LANE_PAIR_MATH1(exp)
  CCMKIT_LANE_PAIR_MATH1(log)
  CCMKIT_LANE_PAIR_MATH1(abs)
#undef CCMKIT_LANE_PAIR_MATH1
  friend LanePair pow(const LanePair& x, const LanePair& y) {
    using std::pow;
    return {pow(x.a, y.a), pow(x.b, y.b)};
  }
};

}  // namespace ccmkit::rmppi
