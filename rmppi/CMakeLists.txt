# ccmkit::rmppi: MPPI, Tube-MPPI and Robust MPPI (Gandhi et al. 2021) on the CPU; the per-rollout
# code in the headers is CCMKIT_HD and shared with the CUDA back end.
find_package(Threads REQUIRED)
ccmkit_add_module(rmppi SOURCES src/thread_pool.cpp DEPS ccmkit::systems ccmkit::ilqg Threads::Threads)
# ccmkit::rmppi_cuda: the CUDA back end (header-only templates in include/ccmkit/rmppi/cuda/, used
# from .cu files). Needs only Eigen, the CUDA runtime and the header parts of ilqg/ccm.
if(CCMKIT_ENABLE_CUDA)
  add_library(ccmkit_rmppi_cuda INTERFACE)
  target_link_libraries(ccmkit_rmppi_cuda INTERFACE ccmkit::rmppi ${CCMKIT_CUDART})
  # Eigen's fixed-size operations are constexpr host functions; device code calls them.
  target_compile_options(ccmkit_rmppi_cuda INTERFACE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr>)
  set_target_properties(ccmkit_rmppi_cuda PROPERTIES EXPORT_NAME rmppi_cuda)
  add_library(ccmkit::rmppi_cuda ALIAS ccmkit_rmppi_cuda)
  install(TARGETS ccmkit_rmppi_cuda EXPORT ccmkitTargets)
  if(TARGET ccmkit::ccm)
    add_subdirectory(bench_gpu)
  endif()
endif()
if(CCMKIT_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
