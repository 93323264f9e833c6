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
