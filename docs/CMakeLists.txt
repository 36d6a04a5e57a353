# Documentation checks, run by ctest with the rest of the suite:
#  - doxygen_warnings: the API reference of the public headers builds without a single Doxygen
#    warning (docs/doxygen/Doxyfile.in sets WARN_AS_ERROR); the HTML lands in <build>/docs/doxygen.
#  - doc_references: no comment or document cites a file that is not in the repository
#    (scripts/check_doc_references.py).
#  - module_layers (+ its self-test): the library modules include one another only downwards, as
#    drawn in docs/architecture.md (scripts/check_layers.py).
#  - doc_code_names (+ its self-test): every function, class, member and path that
#    docs/architecture.md (and the other code-facing documents listed below) names in backticks
#    exists in the sources (scripts/check_doc_names.py).
find_package(Doxygen QUIET)
if(DOXYGEN_FOUND)
  configure_file(doxygen/Doxyfile.in ${CMAKE_CURRENT_BINARY_DIR}/Doxyfile @ONLY)
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/doxygen)
  add_custom_target(ccmkit_doxygen COMMAND Doxygen::doxygen ${CMAKE_CURRENT_BINARY_DIR}/Doxyfile
                    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} COMMENT "API reference (Doxygen)")
  add_test(NAME doxygen_warnings COMMAND Doxygen::doxygen ${CMAKE_CURRENT_BINARY_DIR}/Doxyfile
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(doxygen_warnings PROPERTIES LABELS "docs")
else()
  message(STATUS "docs: doxygen not found (scripts/setup.sh installs it): the test doxygen_warnings is not run")
endif()
find_package(Python3 COMPONENTS Interpreter QUIET)
if(Python3_Interpreter_FOUND)
  add_test(NAME doc_references COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/scripts/check_doc_references.py
           ${PROJECT_SOURCE_DIR})
  set_tests_properties(doc_references PROPERTIES LABELS "docs" SKIP_RETURN_CODE 77)
  add_test(NAME module_layers COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/scripts/check_layers.py
           ${PROJECT_SOURCE_DIR})
  add_test(NAME module_layers_self_test COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/scripts/check_layers.py
           --self-test)
  set_tests_properties(module_layers module_layers_self_test PROPERTIES LABELS "docs")
  add_test(NAME doc_code_names COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/scripts/check_doc_names.py
           ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/docs/architecture.md ${PROJECT_SOURCE_DIR}/docs/paper_map.md
           ${PROJECT_SOURCE_DIR}/docs/lemma3.md ${PROJECT_SOURCE_DIR}/docs/models.md
           ${PROJECT_SOURCE_DIR}/docs/metric_format.md)
  add_test(NAME doc_code_names_self_test COMMAND Python3::Interpreter ${PROJECT_SOURCE_DIR}/scripts/check_doc_names.py
           --self-test)
  set_tests_properties(doc_code_names doc_code_names_self_test PROPERTIES LABELS "docs")
endif()
