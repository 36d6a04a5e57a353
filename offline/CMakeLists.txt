# ccmkit::offline: CCM synthesis as a nonlinear program (Ipopt), dense certification, and the
# `ccmkit` command line. Host only (never part of CCMKIT_GPU_ONLY builds).
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)

ccmkit_add_module(offline
  SOURCES
    src/polynomial_basis.cpp
    src/dual_metric.cpp
    src/system_model.cpp
    src/ccm_nlp.cpp
    src/certifier.cpp
    src/synthesis.cpp
    src/presets.cpp
    src/metric_io.cpp
    src/geodesic_tool.cpp
  DEPS ccmkit::systems ccmkit::ccm Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::IPOPT Threads::Threads)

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
