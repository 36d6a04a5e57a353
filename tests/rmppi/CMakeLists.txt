ccmkit_add_test(test_rmppi
  SOURCES test_sampling.cpp test_free_energy.cpp test_controllers.cpp test_closed_loop.cpp
  LIBS ccmkit::rmppi LABELS rmppi)
# CCM feedback plug-in (needs the ccm module's CcmFeedback).
if(EXISTS ${PROJECT_SOURCE_DIR}/ccm/include/ccmkit/ccm/ccm_feedback.hpp)
  ccmkit_add_test(test_rmppi_ccm SOURCES test_ccm_feedback.cpp test_exception_safety.cpp LIBS ccmkit::rmppi ccmkit::ccm LABELS rmppi)
  # The cart pendulum's certified metric is read from the source tree.
  target_compile_definitions(test_rmppi_ccm PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # Lemma 3 in the contraction metric (the committed Manchester-3 metric is read from the source tree).
  ccmkit_add_test(test_rmppi_lemma3 SOURCES test_lemma3_metric.cpp LIBS ccmkit::rmppi ccmkit::ccm LABELS rmppi)
  target_compile_definitions(test_rmppi_lemma3 PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
# The batched SIMD noise against the scalar reference (needs xsimd, Debian libxsimd-dev).
if(TARGET ccmkit_xsimd)
  # On the baseline lanes (SSE2, 4 lanes) and, as test_simd_noise_avx2, on the AVX2 lanes of the
  # batched executor's translation units (CCMKIT_SIMD_AVX2).
  ccmkit_add_test(test_simd_noise SOURCES test_simd_noise.cpp LIBS ccmkit::rmppi ccmkit_xsimd LABELS rmppi)
  if(CCMKIT_SIMD_AVX2)
    ccmkit_add_test(test_simd_noise_avx2 SOURCES test_simd_noise.cpp LIBS ccmkit::rmppi ccmkit_xsimd LABELS rmppi)
    ccmkit_simd_target(test_simd_noise_avx2)
  endif()
  # The batched executor against the scalar one (parity in float), on the lanes the programs use.
  ccmkit_add_test(test_batched SOURCES test_batched.cpp LIBS ccmkit_example_diff_drive ccmkit_xsimd LABELS rmppi)
  ccmkit_simd_target(test_batched)
endif()
if(CCMKIT_ENABLE_CUDA)
  ccmkit_add_gpu_test(test_rmppi_gpu SOURCES test_rmppi_gpu.cu LIBS ccmkit::rmppi)
  ccmkit_add_gpu_test(test_diff_drive_gpu SOURCES test_diff_drive_gpu.cu LIBS ccmkit_example_diff_drive)
endif()
if(CCMKIT_ENABLE_CUDA AND TARGET ccmkit::rmppi_cuda)
  # The CUDA back end against the CPU controllers (parity), skipped without a GPU.
  ccmkit_add_gpu_test(test_rmppi_cuda SOURCES test_rmppi_cuda.cu LIBS ccmkit::rmppi_cuda ccmkit::ccm)
  target_compile_definitions(test_rmppi_cuda PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
# The differential-drive benchmark problem. Its start-to-goal closed loop (about 3800 MPPI iterations
# of 1024 x 100 rollouts) is a hidden Catch2 test run as its own ctest entry, labelled closed_loop
# rather than unit, so the sanitizer pass (ctest -L unit) leaves it out.
ccmkit_add_test(test_diff_drive SOURCES test_diff_drive.cpp LIBS ccmkit_example_diff_drive LABELS rmppi)
add_test(NAME test_diff_drive_closed_loop COMMAND test_diff_drive "[closed_loop]")
set_tests_properties(test_diff_drive_closed_loop PROPERTIES LABELS "rmppi;closed_loop")
