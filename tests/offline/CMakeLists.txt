ccmkit_add_test(test_offline
  SOURCES test_nlp.cpp test_certifier.cpp test_synthesis.cpp test_cli.cpp test_geodesic_tool.cpp test_faults.cpp
  LIBS ccmkit::offline ccmkit_cli
  LABELS offline)
# Internal headers (the NLP's derivative test hook) and paths the tests need.
target_include_directories(test_offline PRIVATE ${PROJECT_SOURCE_DIR}/offline/src)
target_compile_definitions(test_offline PRIVATE
  CCMKIT_OFFLINE_METRICS_DIR="${PROJECT_SOURCE_DIR}/offline/metrics"
  CCMKIT_CLI_PATH="$<TARGET_FILE:ccmkit>")
add_dependencies(test_offline ccmkit)
