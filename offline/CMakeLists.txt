# ccmkit::offline: CCM synthesis as sampled LMIs (DSDP) or a nonlinear program (Ipopt), dense certification, and the
# `ccmkit` command line. Host only (never part of CCMKIT_GPU_ONLY builds).
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
# DSDP (Debian libdsdp-dev): the interior-point SDP solver of the convex back end (src/ccm_sdp.cpp).
find_path(DSDP_INCLUDE_DIR dsdp/dsdp5.h REQUIRED)
find_library(DSDP_LIBRARY NAMES dsdp REQUIRED)
# SDPA (Debian libsdpa-dev, a static library built with MUMPS): the default SDP solver.
find_path(SDPA_INCLUDE_DIR sdpa_call.h REQUIRED)
find_library(SDPA_LIBRARY NAMES libsdpa.a sdpa REQUIRED)
find_library(DMUMPS_SEQ_LIBRARY NAMES dmumps_seq REQUIRED)
find_package(LAPACK REQUIRED)
# NLopt: local maximisation of the violation in the certifier (src/certifier.cpp).
find_package(NLopt CONFIG REQUIRED)

ccmkit_add_module(offline
  SOURCES
    src/polynomial_basis.cpp
    src/dual_metric.cpp
    src/system_model.cpp
    src/ccm_nlp.cpp
    src/ccm_sdp.cpp
    src/certifier.cpp
    src/synthesis.cpp
    src/presets.cpp
    src/metric_io.cpp
    src/geodesic_tool.cpp
  DEPS ccmkit::systems ccmkit::ccm Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::IPOPT Threads::Threads NLopt::nlopt ${DSDP_LIBRARY}
                   ${SDPA_LIBRARY} ${DMUMPS_SEQ_LIBRARY} ${LAPACK_LIBRARIES})
target_include_directories(ccmkit_offline PRIVATE ${DSDP_INCLUDE_DIR} ${SDPA_INCLUDE_DIR})

# The command line: its commands as a function (run_cli, src/cli/cli.hpp) in a small library that
# the tool, the tests and the fuzzer (fuzz/) link, and the tool itself.
add_library(ccmkit_cli STATIC src/cli/cli.cpp)
target_link_libraries(ccmkit_cli PUBLIC ccmkit::offline PRIVATE CLI11::CLI11 nlohmann_json::nlohmann_json)
target_include_directories(ccmkit_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src/cli)
ccmkit_target_warnings(ccmkit_cli)
add_executable(ccmkit src/cli/main.cpp)
target_link_libraries(ccmkit PRIVATE ccmkit_cli)
ccmkit_target_warnings(ccmkit)
install(TARGETS ccmkit RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(CCMKIT_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
