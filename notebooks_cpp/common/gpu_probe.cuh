#pragma once
// The GPU probe of a comparison program's .cu file (backend.hpp): is a CUDA device usable, and
// which one. Included only by .cu files (CCMKIT_ENABLE_CUDA builds).

#include <cuda_runtime.h>

#include <string>

#include "backend.hpp"
#include "ccmkit/rmppi/cuda/device_memory.cuh"

namespace ccmkit::notebooks {

/// "NVIDIA H100 80GB HBM3 (sm_90, 79 GiB)" of the current device.
inline std::string gpu_device_description() {
  int dev = 0;
  cudaDeviceProp p{};
  if (cudaGetDevice(&dev) != cudaSuccess || cudaGetDeviceProperties(&p, dev) != cudaSuccess) return "unknown CUDA device";
  return std::string(p.name) + " (sm_" + std::to_string(p.major) + std::to_string(p.minor) + ", " +
         std::to_string(p.totalGlobalMem >> 30) + " GiB)";
}

/// The probe of a program built with its GPU back end: rmppi::cuda::device_available().
inline GpuProbe probe_gpu() {
  GpuProbe p;
  p.built = true;
  p.available = rmppi::cuda::device_available(&p.why);
  if (p.available) p.device = gpu_device_description();
  return p;
}

}  // namespace ccmkit::notebooks
