find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
list(APPEND test_sources ${CMAKE_CURRENT_SOURCE_DIR}/test_util.cpp)
add_executable(treerecon_tests ${test_sources})
get_property(modules GLOBAL PROPERTY TREERECON_MODULES)
target_link_libraries(treerecon_tests PRIVATE ${modules} treerecon_opencv_codecs GTest::gtest GTest::gtest_main GTest::gmock)
target_include_directories(treerecon_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
# Fixtures made by us, the real data shared beside the project (tests skip when absent), and the CLI.
target_compile_definitions(treerecon_tests PRIVATE
  TREERECON_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data"
  TREERECON_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
  TREERECON_CLI="$<TARGET_FILE:treerecon>"
  TREERECON_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(treerecon_tests treerecon)
treerecon_warnings(treerecon_tests)
treerecon_sanitize(treerecon_tests)
gtest_discover_tests(treerecon_tests DISCOVERY_TIMEOUT 60
                     PROPERTIES ENVIRONMENT "TREERECON_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp")

# `treerecon view` end to end in headless Chromium (web/viewer/test/e2e.js); exit 77 = skipped
# when Chromium, node or web/viewer/node_modules is missing.
find_program(TREERECON_NODE node)
if(TREERECON_NODE)
  add_test(NAME view_e2e COMMAND ${TREERECON_NODE} ${PROJECT_SOURCE_DIR}/web/viewer/test/e2e.js
                                 $<TARGET_FILE:treerecon> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/tmp)
else()
  add_test(NAME view_e2e COMMAND ${CMAKE_COMMAND} -E echo "SKIP: node not found")
  set_tests_properties(view_e2e PROPERTIES DISABLED TRUE)
endif()
set_tests_properties(view_e2e PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The installed package (#18): `cmake --install` into a temporary prefix, then examples/embed
# finds it with find_package(treerecon), links treerecon::treerecon, builds and runs.
add_test(NAME embed_example
         COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                 -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/tmp/embed_example -DCONFIG=$<CONFIG>
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_example.cmake)
set_tests_properties(embed_example PROPERTIES TIMEOUT 600)

# `treerecon batch` on a real one-node Slurm (#19 item 4): munged, slurmctld and slurmd started
# in a temporary folder, 20 jobs as 4 array tasks, one killed and resubmitted, then the merge;
# exit 77 = skipped when Debian's slurm packages are absent.
add_test(NAME slurm_batch
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/slurm_batch_test.sh $<TARGET_FILE:treerecon>
                 ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/tmp/slurm_batch)
set_tests_properties(slurm_batch PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)
