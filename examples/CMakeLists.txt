# Example problems composed from the libraries (not part of them, not installed): research problems
# that the benchmarks and tests share.

# The differential-drive MPPI benchmark problem (model, obstacle map, cost, settings), header-only.
add_library(ccmkit_example_diff_drive INTERFACE)
target_include_directories(ccmkit_example_diff_drive INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/diff_drive/include)
target_link_libraries(ccmkit_example_diff_drive INTERFACE ccmkit::rmppi)
