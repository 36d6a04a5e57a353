# Smoke tests of the comparison programs (tiny sizes): every output file exists, every number is finite.
if(TARGET ccmkit_ilqg_tracking_lib AND TARGET ccmkit_contraction_validation_lib AND TARGET ccmkit_controller_comparison_lib
   AND TARGET ccmkit_free_energy_bound_lib)
  ccmkit_add_test(test_notebooks_smoke SOURCES test_notebooks_smoke.cpp
    LIBS ccmkit_ilqg_tracking_lib ccmkit_contraction_validation_lib ccmkit_controller_comparison_lib
    ccmkit_free_energy_bound_lib LABELS notebooks)
endif()
