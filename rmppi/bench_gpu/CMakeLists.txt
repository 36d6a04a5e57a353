# Timings of the CUDA back end: a plain program (no Google Benchmark on the GPU machine).
add_executable(bench_rmppi_gpu bench_rmppi_gpu.cu)
target_link_libraries(bench_rmppi_gpu PRIVATE ccmkit::rmppi_cuda ccmkit::ccm ccmkit_example_diff_drive)
target_compile_definitions(bench_rmppi_gpu PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
ccmkit_target_warnings(bench_rmppi_gpu)
