add_executable(bench_ccm bench_ccm.cpp)
target_link_libraries(bench_ccm PRIVATE ccmkit::ccm benchmark::benchmark)
target_compile_definitions(bench_ccm PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
ccmkit_target_warnings(bench_ccm)
