# iLQG: solver, costs, Riccati backward pass and tracking gains. The templates are header-only;
# validation messages are compiled once here.
ccmkit_add_module(ilqg SOURCES src/validation.cpp DEPS ccmkit::systems Eigen3::Eigen)
if(CCMKIT_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
