# Comparison programs. Each program is a library function run_<name>(settings, out_dir) plus a thin
# command-line main; ccmkit_main_job runs all of them with their embedded defaults and writes an index.
find_package(CLI11 REQUIRED)

add_library(ccmkit_notebook_common STATIC common/report.cpp)
target_include_directories(ccmkit_notebook_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_compile_features(ccmkit_notebook_common PUBLIC cxx_std_20)
ccmkit_target_warnings(ccmkit_notebook_common)

# iLQG tracking demonstration (PVTOL): nominal trajectory by iLQG, closed loop with the tracking gains.
add_library(ccmkit_ilqg_tracking_lib STATIC ilqg_tracking/ilqg_tracking.cpp)
target_include_directories(ccmkit_ilqg_tracking_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ccmkit_ilqg_tracking_lib PUBLIC ccmkit::ilqg ccmkit_notebook_common)
ccmkit_target_warnings(ccmkit_ilqg_tracking_lib)
add_executable(ccmkit_ilqg_tracking ilqg_tracking/main.cpp)
target_link_libraries(ccmkit_ilqg_tracking PRIVATE ccmkit_ilqg_tracking_lib CLI11::CLI11)
ccmkit_target_warnings(ccmkit_ilqg_tracking)

# Exponential-tracking validation: CCM (certified metric) vs iLQG on Manchester-3 and the double integrator.
add_library(ccmkit_contraction_validation_lib STATIC contraction_validation/contraction_validation.cpp)
target_include_directories(ccmkit_contraction_validation_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ccmkit_contraction_validation_lib PUBLIC ccmkit::ilqg ccmkit::ccm ccmkit_notebook_common Threads::Threads)
target_compile_definitions(ccmkit_contraction_validation_lib PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
ccmkit_target_warnings(ccmkit_contraction_validation_lib)
add_executable(ccmkit_contraction_validation contraction_validation/main.cpp)
target_link_libraries(ccmkit_contraction_validation PRIVATE ccmkit_contraction_validation_lib CLI11::CLI11)
ccmkit_target_warnings(ccmkit_contraction_validation)

# MPPI vs Tube-MPPI vs RMPPI on the double-integrator circle task.
add_library(ccmkit_controller_comparison_lib STATIC controller_comparison/controller_comparison.cpp)
target_include_directories(ccmkit_controller_comparison_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ccmkit_controller_comparison_lib PUBLIC ccmkit::rmppi ccmkit_notebook_common)
ccmkit_target_warnings(ccmkit_controller_comparison_lib)
add_executable(ccmkit_controller_comparison controller_comparison/main.cpp)
target_link_libraries(ccmkit_controller_comparison PRIVATE ccmkit_controller_comparison_lib CLI11::CLI11)
ccmkit_target_warnings(ccmkit_controller_comparison)

# Free-energy growth vs the Lemma 3 bound (the paper's Fig. 1): RMPPI with CCM and with iLQG feedback.
add_library(ccmkit_free_energy_bound_lib STATIC free_energy_bound/free_energy_bound.cpp)
target_include_directories(ccmkit_free_energy_bound_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ccmkit_free_energy_bound_lib PUBLIC ccmkit::rmppi ccmkit::ccm ccmkit_notebook_common)
target_compile_definitions(ccmkit_free_energy_bound_lib PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
ccmkit_target_warnings(ccmkit_free_energy_bound_lib)
add_executable(ccmkit_free_energy_bound free_energy_bound/main.cpp)
target_link_libraries(ccmkit_free_energy_bound PRIVATE ccmkit_free_energy_bound_lib CLI11::CLI11)
ccmkit_target_warnings(ccmkit_free_energy_bound)

add_executable(ccmkit_main_job main_job.cpp)
target_link_libraries(ccmkit_main_job PRIVATE ccmkit_ilqg_tracking_lib ccmkit_contraction_validation_lib
  ccmkit_controller_comparison_lib ccmkit_free_energy_bound_lib ccmkit_racing_run CLI11::CLI11)
ccmkit_target_warnings(ccmkit_main_job)

# AutoRally-style racing benchmark (issue 7): support library, ccmkit_racing.
add_subdirectory(racing)
