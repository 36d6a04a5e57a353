# The car models are header-only code of the racing program (notebooks_cpp/racing/include), built
# on ccmkit::systems: their tests build in every configuration.
ccmkit_add_test(test_racing_models SOURCES test_car_models.cpp LIBS ccmkit::systems LABELS racing)
target_include_directories(test_racing_models PRIVATE ${PROJECT_SOURCE_DIR}/notebooks_cpp/racing/include)
# The lane forms of the models and costs against their scalar forms (rmppi's batched lanes: xsimd).
if(TARGET ccmkit_xsimd AND TARGET ccmkit::rmppi)
  target_link_libraries(test_racing_models PRIVATE ccmkit::rmppi ccmkit_xsimd)
  target_compile_definitions(test_racing_models PRIVATE CCMKIT_RACING_TEST_LANES=1)
  ccmkit_simd_target(test_racing_models)
endif()
# The racing support library lives in notebooks_cpp/ (absent with CCMKIT_BUILD_NOTEBOOKS=OFF or
# CCMKIT_GPU_ONLY).
if(TARGET ccmkit_racing_lib)
  ccmkit_add_test(test_racing SOURCES test_track.cpp test_laps.cpp test_costs.cpp test_training.cpp test_lqr.cpp
                  LIBS ccmkit_racing_lib LABELS racing)
endif()
if(TARGET ccmkit_racing_run)
  ccmkit_add_test(test_racing_program SOURCES test_race.cpp LIBS ccmkit_racing_run LABELS racing)
  target_include_directories(test_racing_program PRIVATE ${PROJECT_SOURCE_DIR}/notebooks_cpp/racing/src)
endif()
if(CCMKIT_ENABLE_CUDA)
  # Header-only racing pieces (costs, cost-map view) are used directly from notebooks_cpp/racing/include.
  ccmkit_add_gpu_test(test_racing_gpu SOURCES test_racing_gpu.cu LIBS ccmkit::systems)
  target_include_directories(test_racing_gpu PRIVATE ${PROJECT_SOURCE_DIR}/notebooks_cpp/racing/include)
endif()
if(CCMKIT_ENABLE_CUDA AND TARGET ccmkit::rmppi_cuda AND TARGET ccmkit::ccm)
  # The racing program's GPU back end against the CPU (GpuLqrTrackingProvider vs LqrTrackingProvider,
  # GpuMppi vs Mppi on the racing models and cost); header-only racing pieces, GPU_ONLY-friendly.
  ccmkit_add_gpu_test(test_racing_cuda SOURCES test_racing_cuda.cu LIBS ccmkit::rmppi_cuda ccmkit::ccm)
  target_include_directories(test_racing_cuda PRIVATE ${PROJECT_SOURCE_DIR}/notebooks_cpp/racing/include)
endif()
