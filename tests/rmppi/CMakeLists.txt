ccmkit_add_test(test_rmppi
  SOURCES test_sampling.cpp test_free_energy.cpp test_controllers.cpp test_closed_loop.cpp
  LIBS ccmkit::rmppi LABELS rmppi)
if(CCMKIT_ENABLE_CUDA)
  ccmkit_add_gpu_test(test_rmppi_gpu SOURCES test_rmppi_gpu.cu LIBS ccmkit::rmppi)
endif()
