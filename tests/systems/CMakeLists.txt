ccmkit_add_test(test_systems SOURCES test_models.cpp test_discretization.cpp test_atomic_file.cpp LIBS ccmkit::systems LABELS systems)
if(CCMKIT_ENABLE_CUDA)
  ccmkit_add_gpu_test(test_systems_gpu SOURCES test_systems_gpu.cu LIBS ccmkit::systems)
endif()
