# ccmkit::ccm: metric evaluation, metric files, Chebyshev geodesics and CCM feedback laws.
# The evaluation path (metric, geodesic solver, feedback) is header-only __host__ __device__ code;
# the metric file reader/writer and the optional NLopt / Ceres geodesic back ends are compiled here.
# NLopt and Ceres are optional (never looked for in CCMKIT_GPU_ONLY builds): without them their
# back ends throw and geodesic_backend_available() reports false.
set(_ccm_sources src/metric_file.cpp src/geodesic_backends.cpp)
set(_ccm_private_deps "")
set(_ccm_definitions "")
set(CCMKIT_CCM_HAVE_NLOPT OFF CACHE INTERNAL "")
set(CCMKIT_CCM_HAVE_CERES OFF CACHE INTERNAL "")
if(NOT CCMKIT_GPU_ONLY)
  find_package(NLopt CONFIG QUIET)
  if(NLopt_FOUND)
    list(APPEND _ccm_sources src/geodesic_nlopt.cpp)
    list(APPEND _ccm_private_deps NLopt::nlopt)
    list(APPEND _ccm_definitions CCMKIT_HAVE_NLOPT=1)
    set(CCMKIT_CCM_HAVE_NLOPT ON CACHE INTERNAL "")
  else()
    message(STATUS "ccm: NLopt not found, the NLopt geodesic back end is disabled")
  endif()
  find_package(Ceres CONFIG QUIET)
  if(Ceres_FOUND)
    list(APPEND _ccm_sources src/geodesic_ceres.cpp)
    list(APPEND _ccm_private_deps Ceres::ceres)
    list(APPEND _ccm_definitions CCMKIT_HAVE_CERES=1)
    set(CCMKIT_CCM_HAVE_CERES ON CACHE INTERNAL "")
  else()
    message(STATUS "ccm: Ceres not found, the Ceres geodesic back end is disabled")
  endif()
endif()
ccmkit_add_module(ccm
  SOURCES ${_ccm_sources}
  DEPS ccmkit::systems nlohmann_json::nlohmann_json
  PRIVATE_DEPS ${_ccm_private_deps})
# PUBLIC so tests and users can ask at compile time which back ends exist.
target_compile_definitions(ccmkit_ccm PUBLIC ${_ccm_definitions})

if(CCMKIT_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
