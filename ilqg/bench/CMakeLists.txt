add_executable(bench_ilqg bench_ilqg.cpp)
target_link_libraries(bench_ilqg PRIVATE ccmkit::ilqg benchmark::benchmark)
ccmkit_target_warnings(bench_ilqg)
