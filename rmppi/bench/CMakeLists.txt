add_executable(bench_rmppi bench_rmppi.cpp)
target_link_libraries(bench_rmppi PRIVATE ccmkit::rmppi benchmark::benchmark)
ccmkit_target_warnings(bench_rmppi)
# RMPPI with CCM feedback (the ccm module's CcmFeedback), when the module is present.
if(TARGET ccmkit::ccm AND EXISTS ${PROJECT_SOURCE_DIR}/ccm/include/ccmkit/ccm/ccm_feedback.hpp)
  add_executable(bench_rmppi_ccm bench_rmppi_ccm.cpp)
  target_link_libraries(bench_rmppi_ccm PRIVATE ccmkit::rmppi ccmkit::ccm benchmark::benchmark)
  ccmkit_target_warnings(bench_rmppi_ccm)
endif()
# The differential-drive benchmark problem of the MPPI-Generic paper (CPU MPPI timings).
add_executable(bench_diff_drive bench_diff_drive.cpp)
target_link_libraries(bench_diff_drive PRIVATE ccmkit_example_diff_drive benchmark::benchmark)
ccmkit_target_warnings(bench_diff_drive)
# Batched SIMD noise (simd_noise.hpp) against the scalar reference: the x86-64 baseline (SSE2, 4
# lanes) and AVX2 (8 lanes, compiled with -mavx2 -mfma; run it only where the CPU has AVX2).
if(TARGET ccmkit_xsimd)
  add_executable(bench_simd_noise bench_simd_noise.cpp)
  target_link_libraries(bench_simd_noise PRIVATE ccmkit::rmppi ccmkit_xsimd benchmark::benchmark)
  ccmkit_target_warnings(bench_simd_noise)
  add_executable(bench_simd_noise_avx2 bench_simd_noise.cpp)
  target_link_libraries(bench_simd_noise_avx2 PRIVATE ccmkit::rmppi ccmkit_xsimd benchmark::benchmark)
  target_compile_options(bench_simd_noise_avx2 PRIVATE -mavx2 -mfma)
  ccmkit_target_warnings(bench_simd_noise_avx2)
endif()
