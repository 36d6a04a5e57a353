# Installs the python component into a scratch prefix and imports ccmkit from there (-P: not from
# the working directory, which is the build tree).
# -DBUILD_DIR, -DPREFIX, -DPYDIR (CCMKIT_PYTHON_INSTALL_DIR), -DPYTHON.
file(REMOVE_RECURSE ${PREFIX})
# Only the python component: the extension links the ccmkit libraries statically.
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --component python --prefix ${PREFIX} RESULT_VARIABLE rc
                OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cmake --install failed (${rc})")
endif()
if(IS_ABSOLUTE ${PYDIR})
  set(site ${PYDIR})
else()
  set(site ${PREFIX}/${PYDIR})
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${site} ${PYTHON} -P -c
  "import ccmkit, numpy; assert ccmkit.__file__.startswith('${site}'), ccmkit.__file__; print(ccmkit.__file__, ccmkit.System('pvtol').f(numpy.zeros(6)))"
  RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "import ccmkit from ${site} failed (${rc})")
endif()
