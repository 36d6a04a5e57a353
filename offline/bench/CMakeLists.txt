add_executable(bench_offline bench_offline.cpp)
target_link_libraries(bench_offline PRIVATE ccmkit::offline benchmark::benchmark)
target_compile_definitions(bench_offline PRIVATE CCMKIT_OFFLINE_METRICS_DIR="${PROJECT_SOURCE_DIR}/offline/metrics")
ccmkit_target_warnings(bench_offline)
