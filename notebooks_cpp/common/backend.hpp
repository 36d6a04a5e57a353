#pragma once
// The back end of a comparison program that samples rollouts (controller_comparison,
// free_energy_bound): the CPU controllers of rmppi/controllers.hpp or the CUDA controllers of
// rmppi/cuda/gpu_controllers.cuh, chosen at run time from the program's `backend` setting
// (auto | cpu | gpu), as ccmkit_racing does. Host only; the device query lives in each program's
// .cu file (gpu_probe.cuh), so this header needs no CUDA.

#include <string>

namespace ccmkit::notebooks {

/// What a program found out about its GPU back end.
struct GpuProbe {
  bool built = false;      ///< the program was compiled with its .cu file (CCMKIT_ENABLE_CUDA)
  bool available = false;  ///< built, and a CUDA device can be used now
  std::string why;         ///< when not available: why not
  std::string device;      ///< when available: "NVIDIA H100 80GB HBM3 (sm_90, 79 GiB)"
};

/// The probe of a program built without its GPU back end.
inline GpuProbe no_gpu_build() {
  GpuProbe p;
  p.why = "this build has no CUDA back end (configured with CCMKIT_ENABLE_CUDA=OFF or without nvcc)";
  return p;
}

/// The back end a run uses and why.
struct Backend {
  bool gpu = false;
  std::string device;  ///< GPU: the device description; CPU: empty
  std::string reason;  ///< "auto: a CUDA device is present", "auto: no GPU back end (...)", "backend = cpu", ...
  const char* name() const { return gpu ? "GPU" : "CPU"; }
};

/// Chooses the back end for `requested`:
///  - "auto": the GPU when probe.available, else the CPU (the reason names probe.why);
///  - "cpu":  the CPU;
///  - "gpu":  the GPU; std::runtime_error "<program>: backend 'gpu' requested, but <probe.why>" when
///            it cannot be used.
/// Anything else: std::invalid_argument naming the value.
Backend choose_backend(const std::string& program, const std::string& requested, const GpuProbe& probe);

}  // namespace ccmkit::notebooks
