# libFuzzer harnesses (CCMKIT_BUILD_FUZZERS=ON, clang only; docs/reliability.md). The top-level
# CMakeLists compiles everything in such a build with -fsanitize=fuzzer-no-link,address,undefined
# so that the libraries are instrumented; each harness links the libFuzzer driver.
#
#   fuzz_metric_file   ccm::parse_metric_string (the metric-file reader)
#   fuzz_network_file  racing::load_network (the racing program's network file)
#   fuzz_cli           the `ccmkit` commands in-process (run_cli) with random arguments and files
#   fuzz_settings      validation of MPPI / Tube-MPPI (iLQG) / RMPPI (CCM) settings, then one step
#   fuzz_geodesic      ccm::GeodesicSolver with random metrics, end points and settings
#
# Each target also gets a ctest entry (label "fuzz") that runs it for a few seconds on its committed
# seed corpus (fuzz/corpus/<target>/), merged into a scratch copy so the source tree is not written.
set(CCMKIT_FUZZ_SECONDS 4 CACHE STRING "Seconds each fuzz target runs in its ctest entry")

function(ccmkit_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  ccmkit_target_warnings(${name})
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus_work/${name})
  add_test(NAME ${name}
           COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
                   UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
                   sh -c "rm -rf '${work}' && mkdir -p '${work}' && '$<TARGET_FILE:${name}>' -max_total_time=${CCMKIT_FUZZ_SECONDS} -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 '${work}' '${corpus}'")
  set_tests_properties(${name} PROPERTIES LABELS "fuzz" TIMEOUT 120)
endfunction()

ccmkit_add_fuzzer(fuzz_metric_file SOURCES fuzz_metric_file.cpp LIBS ccmkit::ccm)
ccmkit_add_fuzzer(fuzz_geodesic SOURCES fuzz_geodesic.cpp LIBS ccmkit::ccm)
ccmkit_add_fuzzer(fuzz_settings SOURCES fuzz_settings.cpp LIBS ccmkit::rmppi ccmkit::ccm)
if(TARGET ccmkit_racing_lib)
  ccmkit_add_fuzzer(fuzz_network_file SOURCES fuzz_network_file.cpp LIBS ccmkit_racing_lib)
endif()
if(TARGET ccmkit_cli)
  ccmkit_add_fuzzer(fuzz_cli SOURCES fuzz_cli.cpp LIBS ccmkit_cli)
endif()
