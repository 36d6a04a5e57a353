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
# Campaigns (docs/campaigns.md): the statistics and the campaign library (unit tests), and the
# programs run as campaigns: `mpirun -np 2` against one process (same bytes; skipped without MPI),
# and a SIGKILLed run resumed, and --shard + --merge, against an uninterrupted run (same bytes).
if(TARGET ccmkit_notebook_common)
  ccmkit_add_test(test_notebooks_campaign SOURCES test_notebooks_campaign.cpp LIBS ccmkit_notebook_common LABELS notebooks)
endif()
set(_ccmkit_campaign_test ${CMAKE_CURRENT_SOURCE_DIR}/campaign_test.sh)
set(_ccmkit_comparison_tiny --backend cpu --steps 10 --samples 64 --horizon 20 --candidate-samples 8 --m3-steps 8
    --m3-samples 16 --m3-horizon 8 --m3-candidate-samples 4 --threads 1)
set(_ccmkit_validation_tiny --duration 1 --dt 0.05 --threads 1)
set(_ccmkit_bound_tiny --backend cpu --steps 20 --samples 32 --horizon 10 --candidate-samples 8 --threads 1)
# ccmkit_add_campaign_tests(<program> <tag> <resume seeds> <tiny program arguments...>): the two
# campaign tests of ccmkit_<program>, test_campaign_mpi_<program> (4 seeds) and
# test_campaign_resume_<program> (<resume seeds> seeds: enough that the run is still going when the
# test kills it after 3 recorded seeds).
function(ccmkit_add_campaign_tests program tag resume_seeds)
  if(NOT TARGET ccmkit_${program})
    return()
  endif()
  add_test(NAME test_campaign_mpi_${program}
           COMMAND bash ${_ccmkit_campaign_test} mpi $<TARGET_FILE:ccmkit_${program}>
                   ${CMAKE_CURRENT_BINARY_DIR}/campaign_mpi_${tag} ${CCMKIT_ENABLE_MPI} "${MPIEXEC_EXECUTABLE}"
                   -- ${ARGN} --seeds 4)
  # Not "unit": the CI's sanitizer job runs -L unit, and OpenMPI's runtime trips LeakSanitizer.
  set_tests_properties(test_campaign_mpi_${program} PROPERTIES LABELS "notebooks;campaign" SKIP_RETURN_CODE 77)
  add_test(NAME test_campaign_resume_${program}
           COMMAND bash ${_ccmkit_campaign_test} resume $<TARGET_FILE:ccmkit_${program}>
                   ${CMAKE_CURRENT_BINARY_DIR}/campaign_resume_${tag} -- ${ARGN} --seeds ${resume_seeds})
  set_tests_properties(test_campaign_resume_${program} PROPERTIES LABELS "unit;notebooks;campaign")
endfunction()
ccmkit_add_campaign_tests(controller_comparison comparison 10 ${_ccmkit_comparison_tiny})
ccmkit_add_campaign_tests(contraction_validation validation 400 ${_ccmkit_validation_tiny})
ccmkit_add_campaign_tests(free_energy_bound bound 12 ${_ccmkit_bound_tiny})
