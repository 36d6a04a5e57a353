#pragma once
// Byte reader of the libFuzzer harnesses: turns the fuzzer's input into typed values. Once the
// bytes run out every read returns zero/empty, so every input decodes to something.

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace ccmkit::fuzz {

class FuzzInput {
 public:
  FuzzInput(const std::uint8_t* data, std::size_t size) : p_(data), n_(size) {}
  std::size_t remaining() const { return n_; }
  std::uint8_t byte() {
    if (n_ == 0) return 0;
    --n_;
    return *p_++;
  }
  template <class T>
  T raw() {
    T v{};
    const std::size_t k = n_ < sizeof(T) ? n_ : sizeof(T);
    std::memcpy(&v, p_, k);
    p_ += k;
    n_ -= k;
    return v;
  }
  /// An integer in [lo, hi].
  long long range(long long lo, long long hi) {
    const auto u = raw<std::uint32_t>();
    return lo + static_cast<long long>(u % static_cast<std::uint64_t>(hi - lo + 1));
  }
  /// A double: mostly "reasonable" values (a byte scaled), sometimes raw bit patterns (NaN, inf,
  /// denormals, huge), so validation and arithmetic both get exercised.
  double real(double scale = 1.0) {
    const std::uint8_t mode = byte();
    if (mode < 200) return scale * (static_cast<double>(raw<std::int16_t>()) / 4096.0);
    if (mode < 230) return raw<double>();
    static const double specials[] = {0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, __builtin_inf(), -__builtin_inf(),
                                      __builtin_nan(""), 1.0, -1.0, 2.0};
    return specials[mode % (sizeof(specials) / sizeof(specials[0]))];
  }
  /// The rest of the input as a string.
  std::string rest() {
    std::string s(reinterpret_cast<const char*>(p_), n_);
    p_ += n_;
    n_ = 0;
    return s;
  }

 private:
  const std::uint8_t* p_;
  std::size_t n_;
};

}  // namespace ccmkit::fuzz
