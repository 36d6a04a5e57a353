# Comparison programs. Each program is a library function run_<name>(settings, out_dir) plus a thin
# command-line main; ccmkit_main_job runs all of them with their embedded defaults and writes an index.
if(CCMKIT_GPU_ONLY)
  # GPU-only builds (the GPU machine: no Ipopt, no package manager) build the programs that have a
  # GPU back end (racing, controller_comparison, free_energy_bound). They need the header-only CLI11:
  # CCMKIT_CLI11_INCLUDE_DIR (a carried copy, e.g. .deps/include holding CLI/CLI.hpp) or an installed
  # package; without either they are skipped.
  set(CCMKIT_CLI11_INCLUDE_DIR "" CACHE PATH "Directory holding CLI/CLI.hpp (empty: find_package)")
  if(CCMKIT_CLI11_INCLUDE_DIR)
    add_library(CLI11::CLI11 INTERFACE IMPORTED)
    set_target_properties(CLI11::CLI11 PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${CCMKIT_CLI11_INCLUDE_DIR}")
  else()
    find_package(CLI11 QUIET)
  endif()
  if(NOT TARGET CLI11::CLI11)
    message(STATUS "notebooks: CLI11 not found (set CCMKIT_CLI11_INCLUDE_DIR): the programs are not built")
    return()
  endif()
else()
  find_package(CLI11 REQUIRED)
endif()

add_library(ccmkit_notebook_common STATIC common/report.cpp common/backend.cpp common/campaign.cpp)
target_include_directories(ccmkit_notebook_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_compile_features(ccmkit_notebook_common PUBLIC cxx_std_20)
# atomic_file.hpp: every report, CSV and plot script is written through a temporary file + rename.
target_link_libraries(ccmkit_notebook_common PUBLIC ccmkit::systems Threads::Threads)
ccmkit_target_warnings(ccmkit_notebook_common)

# Campaigns over MPI ranks (docs/campaigns.md): optional. Only the program executables link MPI,
# through ccmkit_notebook_process (process_communicator.cpp); the program libraries see the
# MPI-free campaign::Communicator. Without MPI the programs run as one process (--shard still works).
find_package(MPI COMPONENTS CXX QUIET)
set(_ccmkit_mpi_default OFF)
if(MPI_CXX_FOUND)
  set(_ccmkit_mpi_default ON)
endif()
option(CCMKIT_ENABLE_MPI "Build the comparison programs with MPI (default ON when MPI is found)" ${_ccmkit_mpi_default})
add_library(ccmkit_notebook_process STATIC common/process_communicator.cpp)
target_link_libraries(ccmkit_notebook_process PUBLIC ccmkit_notebook_common)
ccmkit_target_warnings(ccmkit_notebook_process)
if(CCMKIT_ENABLE_MPI)
  if(NOT MPI_CXX_FOUND)
    message(FATAL_ERROR "CCMKIT_ENABLE_MPI is ON but find_package(MPI COMPONENTS CXX) found no MPI (Debian: libopenmpi-dev)")
  endif()
  target_link_libraries(ccmkit_notebook_process PRIVATE MPI::MPI_CXX)
  target_compile_definitions(ccmkit_notebook_process PRIVATE CCMKIT_NOTEBOOK_MPI=1)
  message(STATUS "notebooks: MPI campaigns enabled (${MPI_CXX_LIBRARIES})")
else()
  message(STATUS "notebooks: MPI campaigns disabled (CCMKIT_ENABLE_MPI=OFF)")
endif()

# The GPU back ends of the programs that sample rollouts: built with CUDA (rmppi's CUDA controllers
# include the ccm module's geodesic headers for the CCM feedback), chosen at run time when a device
# is present (--backend auto|cpu|gpu).
if(CCMKIT_ENABLE_CUDA AND TARGET ccmkit::rmppi_cuda AND TARGET ccmkit::ccm)
  set(CCMKIT_NOTEBOOKS_GPU ON)
else()
  set(CCMKIT_NOTEBOOKS_GPU OFF)
endif()

# ccmkit_add_program(<name> LIBS ... [READS_SOURCE_TREE] [GPU_SOURCE <file>] [SIMD_SOURCE <file>]): library
# ccmkit_<name>_lib from <name>/<name>.cpp (the run_<name>() function the main job calls) and the
# thin command-line program ccmkit_<name> from <name>/main.cpp. READS_SOURCE_TREE defines
# CCMKIT_SOURCE_DIR for programs that read committed files (metrics) from the source tree.
# GPU_SOURCE: the program's GPU back end (<name>/<file>, a .cu file), compiled into the library with
# CCMKIT_NOTEBOOK_CUDA=1 when CCMKIT_NOTEBOOKS_GPU is on. SIMD_SOURCE: the CPU back end with the
# batched SIMD executor (<name>/<file>), compiled into the library, for AVX2 under CCMKIT_SIMD_AVX2,
# when xsimd is found (CCMKIT_HAVE_XSIMD=1; the settings' default executor is then simd).
function(ccmkit_add_program name)
  cmake_parse_arguments(ARG "READS_SOURCE_TREE" "GPU_SOURCE;SIMD_SOURCE" "LIBS" ${ARGN})
  set(lib ccmkit_${name}_lib)
  add_library(${lib} STATIC ${name}/${name}.cpp)
  target_include_directories(${lib} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${lib} PUBLIC ${ARG_LIBS} ccmkit_notebook_common)
  if(ARG_READS_SOURCE_TREE)
    target_compile_definitions(${lib} PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  endif()
  # PUBLIC: the settings structs' default executor depends on CCMKIT_HAVE_XSIMD.
  if(ARG_SIMD_SOURCE AND TARGET ccmkit_xsimd)
    target_sources(${lib} PRIVATE ${name}/${ARG_SIMD_SOURCE})
    ccmkit_simd_sources(${name}/${ARG_SIMD_SOURCE})
    target_link_libraries(${lib} PUBLIC ccmkit_xsimd)
    target_compile_definitions(${lib} PUBLIC CCMKIT_HAVE_XSIMD=1)
  endif()
  if(ARG_GPU_SOURCE AND CCMKIT_NOTEBOOKS_GPU)
    target_sources(${lib} PRIVATE ${name}/${ARG_GPU_SOURCE})
    target_link_libraries(${lib} PRIVATE ccmkit::rmppi_cuda)
    target_compile_definitions(${lib} PRIVATE CCMKIT_NOTEBOOK_CUDA=1)
  endif()
  ccmkit_target_warnings(${lib})
  add_executable(ccmkit_${name} ${name}/main.cpp)
  target_link_libraries(ccmkit_${name} PRIVATE ${lib} ccmkit_notebook_process CLI11::CLI11)
  ccmkit_target_warnings(ccmkit_${name})
endfunction()

# MPPI vs Tube-MPPI vs RMPPI (iLQG and CCM feedback) on the double-integrator circle task and
# Manchester-3 regulation.
ccmkit_add_program(controller_comparison LIBS ccmkit::rmppi ccmkit::ccm Threads::Threads READS_SOURCE_TREE
                   GPU_SOURCE controller_comparison_gpu.cu SIMD_SOURCE controller_comparison_simd.cpp)
# Free-energy growth vs the Lemma 3 bound (the paper's Fig. 1): RMPPI with CCM and with iLQG feedback.
ccmkit_add_program(free_energy_bound LIBS ccmkit::rmppi ccmkit::ccm READS_SOURCE_TREE GPU_SOURCE free_energy_bound_gpu.cu
                   SIMD_SOURCE free_energy_bound_simd.cpp)
# AutoRally-style racing benchmark (issue 7): support library, ccmkit_racing.
add_subdirectory(racing)
if(CCMKIT_GPU_ONLY)
  return()  # the programs without a GPU back end and the main job are not part of GPU-only builds
endif()

# iLQG tracking demonstration (PVTOL): nominal trajectory by iLQG, closed loop with the tracking gains.
ccmkit_add_program(ilqg_tracking LIBS ccmkit::ilqg)
# Exponential-tracking validation: CCM (certified metric) vs iLQG on Manchester-3 and the double integrator.
ccmkit_add_program(contraction_validation LIBS ccmkit::ilqg ccmkit::ccm Threads::Threads READS_SOURCE_TREE)

add_executable(ccmkit_main_job main_job.cpp)
target_link_libraries(ccmkit_main_job PRIVATE ccmkit_ilqg_tracking_lib ccmkit_contraction_validation_lib
  ccmkit_controller_comparison_lib ccmkit_free_energy_bound_lib ccmkit_racing_run CLI11::CLI11)
ccmkit_target_warnings(ccmkit_main_job)
