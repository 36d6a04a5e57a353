// The GPU controllers of one built-in system (see controller_gpu_impl.cuh).
#include "ccmkit/systems/kinematic_car.hpp"
#include "controller_gpu_impl.cuh"

CCMKIT_RUNTIME_INSTANTIATE_GPU_CONTROLLERS(ccmkit::KinematicCar<double>);
