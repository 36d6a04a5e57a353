#include "backend.hpp"

#include <stdexcept>

namespace ccmkit::notebooks {

Backend choose_backend(const std::string& program, const std::string& requested, const GpuProbe& probe) {
  Backend b;
  if (requested == "cpu") {
    b.reason = "backend = cpu";
    return b;
  }
  if (requested != "auto" && requested != "gpu")
    throw std::invalid_argument(program + ": backend '" + requested + "', expected auto, cpu or gpu");
  if (!probe.available) {
    if (requested == "gpu") throw std::runtime_error(program + ": backend 'gpu' requested, but " + probe.why);
    b.reason = "auto: no GPU back end (" + probe.why + ")";
    return b;
  }
  b.gpu = true;
  b.device = probe.device;
  b.reason = requested == "gpu" ? "backend = gpu" : "auto: a CUDA device is present";
  return b;
}

}  // namespace ccmkit::notebooks
