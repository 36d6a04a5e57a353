# Smoke tests of the comparison programs (tiny sizes): every output file exists, every number is finite.
if(TARGET ccmkit_ilqg_tracking_lib AND TARGET ccmkit_contraction_validation_lib AND TARGET ccmkit_controller_comparison_lib
   AND TARGET ccmkit_free_energy_bound_lib)
  ccmkit_add_test(test_notebooks_smoke SOURCES test_notebooks_smoke.cpp
    LIBS ccmkit_ilqg_tracking_lib ccmkit_contraction_validation_lib ccmkit_controller_comparison_lib
    ccmkit_free_energy_bound_lib LABELS notebooks)
endif()
# The programs with a GPU back end (also built in CCMKIT_GPU_ONLY configurations): the back-end
# choice without a GPU (a host test), and tiny GPU runs of both (a GPU test, skipped without a device).
if(TARGET ccmkit_controller_comparison_lib AND TARGET ccmkit_free_energy_bound_lib)
  ccmkit_add_test(test_notebooks_backend SOURCES test_notebooks_backend.cpp test_statistics.cpp
    LIBS ccmkit_controller_comparison_lib ccmkit_free_energy_bound_lib LABELS notebooks)
  if(CCMKIT_ENABLE_CUDA AND TARGET ccmkit::rmppi_cuda AND TARGET ccmkit::ccm)  # the libraries have their .cu files
    ccmkit_add_gpu_test(test_notebooks_cuda SOURCES test_notebooks_cuda.cpp
      LIBS ccmkit_controller_comparison_lib ccmkit_free_energy_bound_lib)
  endif()
endif()
