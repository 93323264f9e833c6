# `import treerecon` (issue #18): pybind11 (Debian's python3-pybind11) against Debian's
# /usr/bin/python3. The module lands in this folder of the build tree (PYTHONPATH=build/<preset>/
# bindings/python) and installs into the interpreter's site-packages layout under the prefix.
pybind11_add_module(treerecon_python MODULE ${CMAKE_CURRENT_SOURCE_DIR}/treerecon_module.cpp)
set_target_properties(treerecon_python PROPERTIES OUTPUT_NAME treerecon LIBRARY_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(treerecon_python PRIVATE treerecon::pipeline treerecon::io)
treerecon_warnings(treerecon_python)
install(TARGETS treerecon_python LIBRARY DESTINATION ${TREERECON_PYTHON_INSTALL_DIR})

if(TREERECON_BUILD_TESTS)
  add_test(NAME python_module COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${PROJECT_SOURCE_DIR}/tests/python)
  set_tests_properties(python_module PROPERTIES ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};TREERECON_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
                                                TIMEOUT 600)
endif()

# The Blender add-on (bindings/blender) headless, where Blender is installed (Debian's blender
# runs the system Python, so it imports this module); skipped otherwise.
if(TREERECON_BUILD_TESTS)
  find_program(TREERECON_BLENDER blender)
  if(TREERECON_BLENDER)
    add_test(NAME blender_addon
             COMMAND ${TREERECON_BLENDER} --background --factory-startup --python-exit-code 1
                     --python ${PROJECT_SOURCE_DIR}/tests/blender/test_addon.py -- ${PROJECT_SOURCE_DIR})
    set_tests_properties(blender_addon PROPERTIES ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}" TIMEOUT 600
                                                  PASS_REGULAR_EXPRESSION "blender add-on test passed")
  else()
    add_test(NAME blender_addon COMMAND ${CMAKE_COMMAND} -E echo "SKIP: blender not found")
    set_tests_properties(blender_addon PROPERTIES DISABLED TRUE)
  endif()
endif()
