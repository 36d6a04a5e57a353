#pragma once
// Comparisons of the GPU back end with the CPU (parity tests): normwise relative errors of vectors
// of scalars and of Eigen vectors, in double whatever the scalar type of either side.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace ccmkit::test {

/// max_i |a_i - b_i| / max(max_i |b_i|, floor): the normwise relative error of a against b; every
/// a_i must be finite.
template <class A, class B>
double rel_err(const std::vector<A>& a, const std::vector<B>& b, double floor = 1e-12) {
  REQUIRE(a.size() == b.size());
  double num = 0, den = floor;
  for (std::size_t i = 0; i < a.size(); ++i) {
    REQUIRE(std::isfinite(double(a[i])));
    num = std::max(num, std::abs(double(a[i]) - double(b[i])));
    den = std::max(den, std::abs(double(b[i])));
  }
  return num / den;
}

/// The entries of a sequence of Eigen vectors, in order, as doubles.
template <class V>
std::vector<double> flatten(const std::vector<V>& v) {
  std::vector<double> out;
  for (const auto& x : v)
    for (int i = 0; i < x.size(); ++i) out.push_back(double(x(i)));
  return out;
}

/// The entries of one Eigen vector as doubles.
template <class V>
std::vector<double> flatten1(const V& x) {
  std::vector<double> out;
  for (int i = 0; i < x.size(); ++i) out.push_back(double(x(i)));
  return out;
}

/// |a - b| / max(1, |b|).
inline double scalar_rel(double a, double b) { return std::abs(a - b) / std::max(1.0, std::abs(b)); }

}  // namespace ccmkit::test
