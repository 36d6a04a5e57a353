// make_controller's GPU dispatch: the registry's system name to the compiled GPU controllers of
// that system (one CUDA source per system, controller_gpu_<name>.cu).
#include "ccmkit/rmppi/cuda/device_memory.cuh"
#include "ccmkit/systems/builtin_systems.hpp"
#include "controller_gpu_impl.cuh"

#define CCMKIT_RUNTIME_EXTERN_GPU(SYS)                                                                                 \
  extern template std::unique_ptr<ccmkit::runtime::Controller>                                                         \
  ccmkit::runtime::detail::make_gpu_controller_typed<SYS>(const SYS&, ccmkit::runtime::Algorithm,                      \
                                                          const ccmkit::runtime::QuadraticCost&,                       \
                                                          const ccmkit::runtime::FeedbackSpec&,                        \
                                                          const ccmkit::runtime::ControllerSettings&,                  \
                                                          ccmkit::runtime::ControllerInfo)
CCMKIT_RUNTIME_EXTERN_GPU(ccmkit::DoubleIntegrator<double>);
CCMKIT_RUNTIME_EXTERN_GPU(ccmkit::Manchester3<double>);
CCMKIT_RUNTIME_EXTERN_GPU(ccmkit::Pvtol<double>);
CCMKIT_RUNTIME_EXTERN_GPU(ccmkit::FlexibleLink<double>);
CCMKIT_RUNTIME_EXTERN_GPU(ccmkit::KinematicCar<double>);

namespace ccmkit::runtime::detail {

bool gpu_device_usable(std::string* reason) { return rmppi::cuda::device_available(reason); }

std::unique_ptr<Controller> make_gpu_controller(Algorithm algorithm, const std::string& system, const QuadraticCost& cost,
                                                const FeedbackSpec& feedback, const ControllerSettings& settings,
                                                ControllerInfo info) {
  return visit_builtin_system(system, [&](auto sys) {
    return make_gpu_controller_typed(sys, algorithm, cost, feedback, settings, info);
  });
}

}  // namespace ccmkit::runtime::detail
