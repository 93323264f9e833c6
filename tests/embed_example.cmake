# ctest `embed_example` (#18): install this build into a temporary prefix, configure and build
# examples/embed against it with find_package(treerecon), run it on the bundled scan and check
# what it prints. Run as: cmake -DBUILD_DIR=... -DSOURCE_DIR=... -DWORK_DIR=... -DCONFIG=... -P this
foreach(v BUILD_DIR SOURCE_DIR WORK_DIR CONFIG)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "embed_example: -D${v}=... missing")
  endif()
endforeach()
set(prefix ${WORK_DIR}/prefix)
set(example_build ${WORK_DIR}/build)
file(REMOVE_RECURSE ${WORK_DIR})

function(run what)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "embed_example: ${what} failed (${rc}):\n${out}\n${err}")
  endif()
  set(last_output "${out}" PARENT_SCOPE)
endfunction()

run("install" ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} --config ${CONFIG})
foreach(f include/treerecon/treerecon.h lib/cmake/treerecon/treereconConfig.cmake
          lib/cmake/treerecon/treereconTargets.cmake bin/treerecon)
  if(NOT EXISTS ${prefix}/${f})
    message(FATAL_ERROR "embed_example: ${f} not installed")
  endif()
endforeach()
run("configure" ${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/embed -B ${example_build} -G Ninja
    -DCMAKE_BUILD_TYPE=${CONFIG} -DCMAKE_PREFIX_PATH=${prefix})
run("build" ${CMAKE_COMMAND} --build ${example_build})
run("run" ${example_build}/embed ${SOURCE_DIR}/examples/scan_small.xyz)
if(NOT last_output MATCHES "points [0-9]+\nnodes ([0-9]+)\nbranches ([0-9]+)")
  message(FATAL_ERROR "embed_example: unexpected output:\n${last_output}")
endif()
if(CMAKE_MATCH_1 LESS 10 OR CMAKE_MATCH_2 LESS 2)
  message(FATAL_ERROR "embed_example: a skeleton of ${CMAKE_MATCH_1} nodes / ${CMAKE_MATCH_2} branches is no tree")
endif()
set(embed_output "${last_output}")
# The Python module, when this build has it (bindings/python): importable from the prefix.
file(GLOB py_modules ${prefix}/lib/python3/dist-packages/treerecon*.so)
if(py_modules)
  run("python import" ${CMAKE_COMMAND} -E env PYTHONPATH=${prefix}/lib/python3/dist-packages /usr/bin/python3 -c
      "import treerecon; print(len(treerecon.read_point_cloud('${SOURCE_DIR}/examples/scan_small.xyz')))")
  message(STATUS "embed_example: installed Python module read ${last_output}")
endif()
file(REMOVE_RECURSE ${WORK_DIR})
message(STATUS "embed_example: ${embed_output}")
