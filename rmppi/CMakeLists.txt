# ccmkit::rmppi: MPPI, Tube-MPPI and Robust MPPI (Gandhi et al. 2021) on the CPU; the per-rollout
# code in the headers is CCMKIT_HD and shared with the CUDA back end.
find_package(Threads REQUIRED)
ccmkit_add_module(rmppi SOURCES src/thread_pool.cpp DEPS ccmkit::systems Threads::Threads)
if(CCMKIT_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
