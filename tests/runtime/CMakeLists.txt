ccmkit_add_test(test_runtime SOURCES test_runtime.cpp LIBS ccmkit::runtime LABELS runtime)
target_compile_definitions(test_runtime PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The GPU run-time controllers against the CPU ones (host code; skipped without a CUDA device).
if(CCMKIT_ENABLE_CUDA)
  ccmkit_add_gpu_test(test_runtime_gpu SOURCES test_runtime_gpu.cpp LIBS ccmkit::runtime)
  target_compile_definitions(test_runtime_gpu PRIVATE CCMKIT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
