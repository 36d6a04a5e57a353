# The soak program (docs/reliability.md): long closed loops of every CPU controller x feedback,
# meant for the ASan + UBSan build. Built with the tests but not registered with ctest (10^4 steps
# per combination under the sanitizers take minutes); run it by hand or from a soak job.
add_executable(ccmkit_soak soak.cpp)
target_link_libraries(ccmkit_soak PRIVATE ccmkit::rmppi ccmkit::ccm)
ccmkit_target_warnings(ccmkit_soak)
