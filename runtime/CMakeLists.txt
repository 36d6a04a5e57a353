# ccmkit::runtime: the run-time layer over the templates (registry of systems by name, type-erased
# systems, controllers, CCM feedback and iLQG with dynamic sizes). One source per system holds
# that system's compiled controllers, so the systems build in parallel.
ccmkit_add_module(runtime
  SOURCES
    src/system.cpp
    src/ccm_feedback.cpp
    src/ilqg.cpp
    src/controller.cpp
    src/controller_double_integrator.cpp
    src/controller_manchester3.cpp
    src/controller_pvtol.cpp
    src/controller_flexible_link.cpp
    src/controller_kinematic_car.cpp
  DEPS ccmkit::systems ccmkit::ilqg ccmkit::ccm ccmkit::rmppi Eigen3::Eigen)
# The GPU controllers (CUDA builds): one CUDA source per system, dispatched from controller.cpp.
if(CCMKIT_ENABLE_CUDA)
  target_sources(ccmkit_runtime PRIVATE
    src/gpu/controller_gpu.cu
    src/gpu/controller_gpu_double_integrator.cu
    src/gpu/controller_gpu_manchester3.cu
    src/gpu/controller_gpu_pvtol.cu
    src/gpu/controller_gpu_flexible_link.cu
    src/gpu/controller_gpu_kinematic_car.cu)
  target_link_libraries(ccmkit_runtime PRIVATE ccmkit::rmppi_cuda)
  target_compile_definitions(ccmkit_runtime PRIVATE CCMKIT_RUNTIME_HAS_GPU)
endif()
