// The GPU controllers of one built-in system (see controller_gpu_impl.cuh).
#include "ccmkit/systems/manchester3.hpp"
#include "controller_gpu_impl.cuh"

CCMKIT_RUNTIME_INSTANTIATE_GPU_CONTROLLERS(ccmkit::Manchester3<double>);
