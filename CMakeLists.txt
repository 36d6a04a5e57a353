cmake_minimum_required(VERSION 3.25)
project(ccmkit VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Control contraction metrics, iLQG and Robust MPPI for nonlinear tracking control")

# Global settings only when ccmkit is the top-level project: as a subproject (add_subdirectory,
# FetchContent) it must not force the parent's build type or standard. Every ccmkit target asks for
# C++20 itself (target_compile_features in cmake/CcmkitModule.cmake).
if(PROJECT_IS_TOP_LEVEL)
  set(CMAKE_CXX_STANDARD 20)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  set(CMAKE_CXX_EXTENSIONS OFF)
  set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(CheckLanguage)

# ---- Options -------------------------------------------------------------------------------
# CCMKIT_GPU_ONLY: build only what needs Eigen + CUDA + Catch2 (systems, ilqg, ccm-online, rmppi
# and their tests). This is the configuration used on the GPU machine, where Ipopt, NLopt and Ceres
# cannot be installed.
option(CCMKIT_GPU_ONLY "Build only the parts that need Eigen, CUDA and Catch2" OFF)
# Tests, benchmarks and programs default to ON only when ccmkit is the top-level project.
option(CCMKIT_BUILD_TESTS "Build the Catch2 unit tests" ${PROJECT_IS_TOP_LEVEL})
option(CCMKIT_BUILD_BENCHMARKS "Build the Google Benchmark programs" ${PROJECT_IS_TOP_LEVEL})
option(CCMKIT_BUILD_NOTEBOOKS "Build the comparison programs in notebooks_cpp/" ${PROJECT_IS_TOP_LEVEL})
option(CCMKIT_SANITIZE "Build host code with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# libFuzzer harnesses in fuzz/ (clang only). Everything in such a build is instrumented for the
# fuzzer and ASan + UBSan, so use a build directory of its own (scripts/run_tests.sh builds one).
option(CCMKIT_BUILD_FUZZERS "Build the libFuzzer harnesses in fuzz/ (requires clang)" OFF)

check_language(CUDA)
if(CMAKE_CUDA_COMPILER)
  set(_ccmkit_cuda_default ON)
else()
  set(_ccmkit_cuda_default OFF)
endif()
option(CCMKIT_ENABLE_CUDA "Build the CUDA targets (default ON when nvcc is found)" ${_ccmkit_cuda_default})

if(CCMKIT_ENABLE_CUDA)
  # Hopper (H100/H200) is the development GPU; set e.g. -DCMAKE_CUDA_ARCHITECTURES="80;90" (or
  # "native") for others. A value given by the user or a parent project wins.
  set(CMAKE_CUDA_ARCHITECTURES 90 CACHE STRING "CUDA architectures to build the GPU back end for")
  enable_language(CUDA)
  # CMake 3.25's NVIDIA module stops at C++17; nvcc >= 12 accepts -std=c++20, so the CUDA20
  # dialect is declared here (later CMake versions do the same themselves).
  if(NOT DEFINED CMAKE_CUDA20_STANDARD_COMPILE_OPTION)
    set(CMAKE_CUDA20_STANDARD_COMPILE_OPTION "-std=c++20")
    set(CMAKE_CUDA20_EXTENSION_COMPILE_OPTION "-std=c++20")
  endif()
  set(CMAKE_CUDA_STANDARD 20)
  set(CMAKE_CUDA_STANDARD_REQUIRED ON)
  find_package(CUDAToolkit REQUIRED)
  # Static CUDA runtime: binaries built here also run on a GPU machine with another toolkit.
  option(CCMKIT_CUDA_STATIC_RUNTIME "Link the CUDA runtime statically" OFF)
  if(CCMKIT_CUDA_STATIC_RUNTIME)
    set(CCMKIT_CUDART CUDA::cudart_static)
  else()
    set(CCMKIT_CUDART CUDA::cudart)
  endif()
endif()

# ---- Dependencies --------------------------------------------------------------------------
# CCMKIT_EIGEN_INCLUDE_DIR / CCMKIT_CATCH2_INCLUDE_DIR let a build use carried header copies
# (the GPU machine has no package manager).
set(CCMKIT_EIGEN_INCLUDE_DIR "" CACHE PATH "Eigen headers (leave empty to use find_package)")
if(CCMKIT_EIGEN_INCLUDE_DIR)
  add_library(Eigen3::Eigen INTERFACE IMPORTED)
  set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${CCMKIT_EIGEN_INCLUDE_DIR}")
else()
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()

# nlohmann-json is header-only; the GPU machine may use a carried copy (CCMKIT_JSON_INCLUDE_DIR).
set(CCMKIT_JSON_INCLUDE_DIR "" CACHE PATH "Directory holding nlohmann/json.hpp (empty: find_package)")
if(CCMKIT_JSON_INCLUDE_DIR)
  add_library(nlohmann_json::nlohmann_json INTERFACE IMPORTED)
  set_target_properties(nlohmann_json::nlohmann_json PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${CCMKIT_JSON_INCLUDE_DIR}")
else()
  find_package(nlohmann_json 3.10 REQUIRED)
endif()

# std::thread (CPU back ends, certifier); found here so every module sees Threads::Threads.
find_package(Threads REQUIRED)

# xsimd (Debian libxsimd-dev, header-only): the batched SIMD sampler (rmppi/batched.hpp,
# simd_lanes.hpp, simd_noise.hpp), its tests and benchmarks, and the programs' default CPU executor.
# Optional: without it those are not built and the programs use the scalar executor. Only the headers are used (Debian's
# xsimd CMake package names an xtl library that the headers do not need).
if(NOT CCMKIT_GPU_ONLY)
  find_path(CCMKIT_XSIMD_INCLUDE_DIR xsimd/xsimd.hpp)
  if(CCMKIT_XSIMD_INCLUDE_DIR)
    add_library(ccmkit_xsimd INTERFACE)
    target_include_directories(ccmkit_xsimd SYSTEM INTERFACE ${CCMKIT_XSIMD_INCLUDE_DIR})
  else()
    message(STATUS "xsimd not found: the batched SIMD sampler, its tests and benchmarks are not built")
  endif()
endif()

if(CCMKIT_BUILD_BENCHMARKS)
  find_package(benchmark QUIET)
  if(NOT benchmark_FOUND)
    message(STATUS "Google Benchmark not found: benchmarks are not built")
    set(CCMKIT_BUILD_BENCHMARKS OFF)
  endif()
endif()

include(CcmkitModule)
include(CcmkitWarnings)

# ---- AVX2 for the batched SIMD sampler -------------------------------------------------------
# The batched CPU executor (rmppi/batched.hpp) runs 8 float lanes per AVX2 register and 4 per SSE2
# one; its speed goals need AVX2. The rest of the project stays on the compiler's baseline (SSE2
# on x86-64): with -mavx2, GCC 12 reports false out-of-bounds warnings throughout Eigen's
# fixed-to-dynamic assignments. So only the translation units that run the batched executor (its
# test and benchmark, the programs' SIMD back ends controller_comparison_simd.cpp and
# free_energy_bound_simd.cpp) are compiled for AVX2, through
# ccmkit_simd_target(<target>), with Eigen's maximum alignment held at the baseline's 16 bytes so
# that every Eigen type has the same layout in both kinds of translation unit.
#   CCMKIT_SIMD_AVX2: ON by default when the machine that configures the build has AVX2; the
#   programs built with it then need an AVX2 CPU (x86-64 from 2013 on).
include(CheckCXXSourceRuns)
set(CMAKE_REQUIRED_FLAGS "-mavx2")
check_cxx_source_runs("int main() { __builtin_cpu_init(); return __builtin_cpu_supports(\"avx2\") ? 0 : 1; }"
                      CCMKIT_HOST_HAS_AVX2)
unset(CMAKE_REQUIRED_FLAGS)
option(CCMKIT_SIMD_AVX2 "Compile the batched SIMD executor's translation units for AVX2" ${CCMKIT_HOST_HAS_AVX2})
function(ccmkit_simd_target tgt)
  if(CCMKIT_SIMD_AVX2)
    target_compile_options(${tgt} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-mavx2>)
    target_compile_definitions(${tgt} PRIVATE EIGEN_MAX_ALIGN_BYTES=16 EIGEN_MAX_STATIC_ALIGN_BYTES=16)
  endif()
endfunction()
# The same for some source files of a target (call it in the directory that adds the sources).
function(ccmkit_simd_sources)
  if(CCMKIT_SIMD_AVX2)
    set_source_files_properties(${ARGN} PROPERTIES COMPILE_OPTIONS "-mavx2"
                                COMPILE_DEFINITIONS "EIGEN_MAX_ALIGN_BYTES=16;EIGEN_MAX_STATIC_ALIGN_BYTES=16")
  endif()
endfunction()
if(CCMKIT_SIMD_AVX2)
  message(STATUS "ccmkit: the batched SIMD executor's translation units are compiled for AVX2 (CCMKIT_SIMD_AVX2)")
endif()

if(CCMKIT_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "CCMKIT_BUILD_FUZZERS needs clang (libFuzzer), got ${CMAKE_CXX_COMPILER_ID}: "
                        "configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-fsanitize=fuzzer-no-link,address,undefined>
                      $<$<COMPILE_LANGUAGE:CXX>:-fno-sanitize-recover=all> $<$<COMPILE_LANGUAGE:CXX>:-fno-omit-frame-pointer>)
  add_link_options(-fsanitize=address,undefined)
endif()

# ---- Modules -------------------------------------------------------------------------------
add_subdirectory(systems)
add_subdirectory(ilqg)
add_subdirectory(ccm)
add_subdirectory(rmppi)
add_subdirectory(runtime)
add_subdirectory(examples)
if(NOT CCMKIT_GPU_ONLY)
  add_subdirectory(offline)
endif()
if(CCMKIT_BUILD_NOTEBOOKS)
  # GPU-only builds get the racing program alone (its GPU back end; notebooks_cpp/CMakeLists.txt).
  add_subdirectory(notebooks_cpp)
endif()

# Python bindings (python/): default ON when pybind11 and the Python 3 headers are found.
if(NOT CCMKIT_GPU_ONLY)
  # Debian's interpreter (where python3-numpy and python3-pytest live) unless one is named with
  # -DPython3_EXECUTABLE=... (a pyenv shim or virtualenv earlier on PATH would otherwise win).
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG QUIET)
endif()
# Not under the sanitizers (CCMKIT_SANITIZE, or a fuzzer build, which instruments everything): an
# ASan-instrumented extension cannot be loaded by a plain interpreter.
if(TARGET pybind11::module AND Python3_Development.Module_FOUND AND NOT CCMKIT_SANITIZE AND NOT CCMKIT_BUILD_FUZZERS)
  set(_ccmkit_python_default ON)
else()
  set(_ccmkit_python_default OFF)
endif()
option(CCMKIT_BUILD_PYTHON "Build the ccmkit Python package (pybind11)" ${_ccmkit_python_default})
if(CCMKIT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(NOT CCMKIT_GPU_ONLY)
    add_subdirectory(docs)  # Doxygen and citation checks (docs/CMakeLists.txt)
  endif()
endif()

# After the tests block (enable_testing) so that the pytest suite registers with ctest.
if(CCMKIT_BUILD_PYTHON)
  message(STATUS "python: building the ccmkit package for ${Python3_EXECUTABLE}")
  add_subdirectory(python)
endif()
if(CCMKIT_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(fuzz)
endif()

# ---- Install and package config ------------------------------------------------------------
include(CMakePackageConfigHelpers)
# Dependencies the exported targets may name (see cmake/ccmkitConfig.cmake.in).
if(TARGET ccmkit_offline)
  set(CCMKIT_CONFIG_NEEDS_IPOPT ON)
endif()
install(EXPORT ccmkitTargets NAMESPACE ccmkit:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ccmkit)
configure_package_config_file(cmake/ccmkitConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/ccmkitConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ccmkit)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/ccmkitConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/ccmkitConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/ccmkitConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/ccmkit)
