# Installs this build tree into a scratch prefix, then configures, builds and runs a tiny consumer
# project that uses find_package(ccmkit) and links ccmkit::systems and ccmkit::ilqg.
add_test(NAME install_consumer
  COMMAND ${CMAKE_COMMAND}
    -DCCMKIT_BUILD_DIR=${CMAKE_BINARY_DIR}
    -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DSCRATCH_DIR=${CMAKE_CURRENT_BINARY_DIR}/scratch
    -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS "install" TIMEOUT 600)
