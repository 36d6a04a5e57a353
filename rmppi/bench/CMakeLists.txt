add_executable(bench_rmppi bench_rmppi.cpp)
target_link_libraries(bench_rmppi PRIVATE ccmkit::rmppi benchmark::benchmark)
ccmkit_target_warnings(bench_rmppi)
