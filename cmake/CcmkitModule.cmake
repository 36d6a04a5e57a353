# ccmkit_add_module(<name> [SOURCES ...] [DEPS ...] [PRIVATE_DEPS ...])
# Creates target ccmkit_<name> with alias ccmkit::<name>, public headers in
# <module>/include/ccmkit/<name>/, installed and exported as ccmkit::<name>.
# A module without sources is an INTERFACE (header-only) library.
function(ccmkit_add_module name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  set(tgt ccmkit_${name})
  if(ARG_SOURCES)
    add_library(${tgt} ${ARG_SOURCES})
    target_include_directories(${tgt} PUBLIC
      $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(${tgt} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
    target_compile_features(${tgt} PUBLIC cxx_std_20)
    set_target_properties(${tgt} PROPERTIES POSITION_INDEPENDENT_CODE ON)
    ccmkit_target_warnings(${tgt})
  else()
    add_library(${tgt} INTERFACE)
    target_include_directories(${tgt} INTERFACE
      $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
    target_link_libraries(${tgt} INTERFACE ${ARG_DEPS})
    target_compile_features(${tgt} INTERFACE cxx_std_20)
  endif()
  set_target_properties(${tgt} PROPERTIES EXPORT_NAME ${name})
  add_library(ccmkit::${name} ALIAS ${tgt})
  install(TARGETS ${tgt} EXPORT ccmkitTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()
