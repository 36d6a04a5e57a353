ccmkit_add_test(test_runtime SOURCES test_runtime.cpp LIBS ccmkit::runtime LABELS runtime)
target_compile_definitions(test_runtime PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
