// libFuzzer harness: the racing program's network file loader (racing::load_network). Contract: any
// file either loads into a network with finite weights, dt > 0 finite and positive scales, or throws
// std::runtime_error naming the problem. The input is written to a file because the loader reads
// from a path.
#include <cstddef>
#include <cstdint>
#include <cmath>
#include <fstream>
#include <stdexcept>
#include <string>

#include <unistd.h>

#include "ccmkit/racing/training.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::string path = "/tmp/ccmkit_fuzz_network_" + std::to_string(::getpid()) + ".json";
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  }
  try {
    const auto m = ccmkit::racing::load_network(path);
    if (!(m.dt > 0) || !std::isfinite(m.dt) || !m.W1.allFinite() || !m.W2.allFinite() || !m.W3.allFinite() ||
        !m.b1.allFinite() || !m.b2.allFinite() || !m.b3.allFinite() || !m.input_scale.allFinite() ||
        !m.output_scale.allFinite() || !m.input_mean.allFinite() || !m.output_mean.allFinite())
      __builtin_trap();  // accepted a network that is not usable
  } catch (const std::runtime_error&) {
  }
  return 0;
}
