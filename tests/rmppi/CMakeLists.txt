ccmkit_add_test(test_rmppi
  SOURCES test_sampling.cpp test_free_energy.cpp test_controllers.cpp test_closed_loop.cpp
  LIBS ccmkit::rmppi LABELS rmppi)
# CCM feedback plug-in (needs the ccm module's CcmFeedback).
if(EXISTS ${PROJECT_SOURCE_DIR}/ccm/include/ccmkit/ccm/ccm_feedback.hpp)
  ccmkit_add_test(test_rmppi_ccm SOURCES test_ccm_feedback.cpp LIBS ccmkit::rmppi ccmkit::ccm LABELS rmppi)
endif()
if(CCMKIT_ENABLE_CUDA)
  ccmkit_add_gpu_test(test_rmppi_gpu SOURCES test_rmppi_gpu.cu LIBS ccmkit::rmppi)
endif()
if(CCMKIT_ENABLE_CUDA AND TARGET ccmkit::rmppi_cuda)
  # The CUDA back end against the CPU controllers (parity), skipped without a GPU.
  ccmkit_add_gpu_test(test_rmppi_cuda SOURCES test_rmppi_cuda.cu LIBS ccmkit::rmppi_cuda ccmkit::ccm)
  target_compile_definitions(test_rmppi_cuda PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
