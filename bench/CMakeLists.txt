find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cpp)
get_property(modules GLOBAL PROPERTY TREERECON_MODULES)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ${modules} treerecon_opencv_codecs benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(${name} PRIVATE TREERECON_SHARED_DATA="${PROJECT_SOURCE_DIR}/../shared/data"
                                             TREERECON_CLI="$<TARGET_FILE:treerecon>")
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src)  # io_bench: the LAZ decoder's private header
  treerecon_warnings(${name})
endforeach()
