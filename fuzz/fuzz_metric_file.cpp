// libFuzzer harness: the metric-file reader (ccm::parse_metric_string, what load_metric_file runs on
// a file's text). Contract: any input either parses into data that passes validate_metric_data, or
// throws ccm::MetricFileError. Any other exception, a crash, a sanitizer report or a hang is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "ccmkit/ccm/metric_file.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const ccmkit::ccm::MetricFileData d = ccmkit::ccm::parse_metric_string(text);
    // Accepted data must be self-consistent and survive a save/parse round trip in memory.
    ccmkit::ccm::validate_metric_data(d);
    const auto again = ccmkit::ccm::parse_metric_json(ccmkit::ccm::to_metric_json(d));
    if (again.coefficients.size() != d.coefficients.size()) __builtin_trap();
  } catch (const ccmkit::ccm::MetricFileError&) {
  }
  return 0;
}
