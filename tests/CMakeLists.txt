# Catch2 v2 (Debian's catch2 package is header-only 2.13). CCMKIT_CATCH2_INCLUDE_DIR lets the GPU
# machine use a carried copy of the header.
set(CCMKIT_CATCH2_INCLUDE_DIR "" CACHE PATH "Directory holding catch2/catch.hpp (empty: find_package)")
if(CCMKIT_CATCH2_INCLUDE_DIR)
  add_library(Catch2::Catch2 INTERFACE IMPORTED)
  set_target_properties(Catch2::Catch2 PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${CCMKIT_CATCH2_INCLUDE_DIR}")
else()
  find_package(Catch2 2.13 REQUIRED)
endif()

# One precompiled Catch2 main shared by all host test executables.
add_library(ccmkit_test_main STATIC common/catch_main.cpp)
target_link_libraries(ccmkit_test_main PUBLIC Catch2::Catch2)
target_include_directories(ccmkit_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_compile_features(ccmkit_test_main PUBLIC cxx_std_20)

# The Catch2 main of the GPU tests, compiled once by the host compiler (it only asks the CUDA
# runtime for a device): compiling Catch2's implementation with nvcc into every GPU test cost about
# a minute per test on 2 cores.
if(CCMKIT_ENABLE_CUDA)
  add_library(ccmkit_gpu_test_main STATIC common/gpu_catch_main.cpp)
  target_link_libraries(ccmkit_gpu_test_main PUBLIC Catch2::Catch2 ${CCMKIT_CUDART})
  target_include_directories(ccmkit_gpu_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
  target_compile_features(ccmkit_gpu_test_main PUBLIC cxx_std_20)
endif()

# ccmkit_add_test(<name> SOURCES ... LIBS ... [LABELS ...])
function(ccmkit_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ccmkit_test_main ${ARG_LIBS})
  ccmkit_target_warnings(${name})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "unit;${ARG_LABELS}")
endfunction()

# ccmkit_add_gpu_test(<name> SOURCES ... LIBS ...): a CUDA test whose main returns 77 (ctest's
# "skipped") with a printed reason when no CUDA device is present, as on CI.
function(ccmkit_add_gpu_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ccmkit_gpu_test_main ${ARG_LIBS})
  target_compile_options(${name} PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr>)
  ccmkit_target_warnings(${name})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS "gpu" SKIP_RETURN_CODE 77)
endfunction()

set(_ccmkit_test_dirs systems ilqg ccm rmppi runtime racing notebooks soak)
if(NOT CCMKIT_GPU_ONLY)
  # offline (Ipopt) and the install test are not part of GPU-only builds (notebooks/ tests only the
  # programs that are built: in GPU-only builds those with a GPU back end).
  list(APPEND _ccmkit_test_dirs offline install)
endif()
foreach(module ${_ccmkit_test_dirs})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt)
    add_subdirectory(${module})
  endif()
endforeach()
