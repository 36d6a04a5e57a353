# The AutoRally-style racing benchmark (issue 7): a support library (track, cost map, costs,
# disturbances, network training, lap timing, plots) and the race program ccmkit_racing.
add_library(ccmkit_racing_lib STATIC
  src/track.cpp
  src/cost_map.cpp
  src/disturbances.cpp
  src/laps.cpp
  src/training.cpp
  src/plot.cpp)
target_include_directories(ccmkit_racing_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ccmkit_racing_lib PUBLIC ccmkit::systems ccmkit::ilqg PRIVATE nlohmann_json::nlohmann_json)
target_compile_features(ccmkit_racing_lib PUBLIC cxx_std_20)
ccmkit_target_warnings(ccmkit_racing_lib)

# The race as a library function run_racing(settings, out_dir) (the notebooks convention, so the
# main job can call it) and its thin command-line main.
# race.cpp: specification, campaign and the CPU scalar back end; race_report.cpp: records -> table
# -> CSV and report.
add_library(ccmkit_racing_run STATIC src/race.cpp src/race_report.cpp)
target_link_libraries(ccmkit_racing_run PUBLIC ccmkit_racing_lib ccmkit::rmppi ccmkit_notebook_common)
ccmkit_target_warnings(ccmkit_racing_run)
# The CPU back end with rmppi's batched SIMD executor (src/race_simd.cpp, AVX2 under
# CCMKIT_SIMD_AVX2), when xsimd is found; the default CPU executor then.
if(TARGET ccmkit_xsimd)
  target_sources(ccmkit_racing_run PRIVATE src/race_simd.cpp)
  ccmkit_simd_sources(src/race_simd.cpp)
  target_link_libraries(ccmkit_racing_run PRIVATE ccmkit_xsimd)
  target_compile_definitions(ccmkit_racing_run PRIVATE CCMKIT_RACING_SIMD=1)
endif()
# The GPU back end (src/race_gpu.cu: the same race loop with rmppi's CUDA controllers), chosen at run
# time when a device is present (--backend auto|cpu|gpu).
if(CCMKIT_ENABLE_CUDA AND TARGET ccmkit::rmppi_cuda AND TARGET ccmkit::ccm)
  target_sources(ccmkit_racing_run PRIVATE src/race_gpu.cu)
  # rmppi_cuda's headers include the ccm module's geodesic headers (node groups of CCM feedback).
  target_link_libraries(ccmkit_racing_run PRIVATE ccmkit::rmppi_cuda ccmkit::ccm)
  target_compile_definitions(ccmkit_racing_run PRIVATE CCMKIT_RACING_CUDA=1)
endif()
add_executable(ccmkit_racing ccmkit_racing.cpp)
target_link_libraries(ccmkit_racing PRIVATE ccmkit_racing_run ccmkit_notebook_process CLI11::CLI11)
ccmkit_target_warnings(ccmkit_racing)
