# The Python package `ccmkit` (pybind11 extension _ccmkit + the pure-Python ccmkit/__init__.py),
# built into <build>/python/ccmkit so that PYTHONPATH=<build>/python imports it from the build tree.
# NO_EXTRAS: no link-time optimisation (gcc ran its 12 LTRANS jobs serially at every link; the
# module is a thin layer over the non-LTO static libraries, so there is little to gain) and no
# stripping.
pybind11_add_module(ccmkit_python MODULE NO_EXTRAS src/module.cpp src/user_system.cpp)
# INSTALL_RPATH_USE_LINK_PATH: the installed module keeps the run path of shared libraries outside
# the build tree (the CUDA runtime of a CUDA build, /usr/local/cuda/lib64), so it imports as is.
set_target_properties(ccmkit_python PROPERTIES OUTPUT_NAME _ccmkit
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python/ccmkit INSTALL_RPATH_USE_LINK_PATH ON)
target_link_libraries(ccmkit_python PRIVATE ccmkit::runtime ccmkit::offline nlohmann_json::nlohmann_json)
target_compile_features(ccmkit_python PRIVATE cxx_std_20)
target_compile_definitions(ccmkit_python PRIVATE CCMKIT_VERSION="${PROJECT_VERSION}")
ccmkit_target_warnings(ccmkit_python)

set(_ccmkit_py_sources ccmkit/__init__.py ccmkit/__init__.pyi ccmkit/_ccmkit.pyi ccmkit/py.typed)
foreach(f IN LISTS _ccmkit_py_sources)
  configure_file(${CMAKE_CURRENT_SOURCE_DIR}/${f} ${PROJECT_BINARY_DIR}/python/${f} COPYONLY)
endforeach()

set(CCMKIT_PYTHON_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/python3/dist-packages"
    CACHE STRING "Where `cmake --install` puts the ccmkit Python package (relative to the prefix or absolute)")
install(TARGETS ccmkit_python LIBRARY DESTINATION ${CCMKIT_PYTHON_INSTALL_DIR}/ccmkit COMPONENT python)
install(FILES ${_ccmkit_py_sources} DESTINATION ${CCMKIT_PYTHON_INSTALL_DIR}/ccmkit COMPONENT python)

if(CCMKIT_BUILD_TESTS)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy, pytest" RESULT_VARIABLE _ccmkit_py_test_deps
                  OUTPUT_QUIET ERROR_QUIET)
  if(_ccmkit_py_test_deps EQUAL 0)
    add_test(NAME python_ccmkit
             COMMAND ${Python3_EXECUTABLE} -m pytest -q ${PROJECT_SOURCE_DIR}/tests/python
             WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
    set_tests_properties(python_ccmkit PROPERTIES LABELS "python"
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;MPLBACKEND=Agg;CCMKIT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  else()
    message(STATUS "python: numpy or pytest missing for ${Python3_EXECUTABLE}; the pytest suite is not registered")
  endif()
endif()

if(CCMKIT_BUILD_TESTS)
  add_test(NAME python_install
    COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DPREFIX=${CMAKE_CURRENT_BINARY_DIR}/install-check
            -DPYDIR=${CCMKIT_PYTHON_INSTALL_DIR} -DPYTHON=${Python3_EXECUTABLE}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/check_install.cmake)
  set_tests_properties(python_install PROPERTIES LABELS "install;python" TIMEOUT 300)
endif()
