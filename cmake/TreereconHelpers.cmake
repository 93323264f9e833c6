# Warnings are set per target, never globally.
function(treerecon_warnings target)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor
                                             -Wno-missing-field-initializers)
  endif()
endfunction()

function(treerecon_sanitize target)
  if(TREERECON_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer
                                             -fno-sanitize-recover=undefined)
    target_link_options(${target} PRIVATE -fsanitize=address,undefined)
  endif()
endfunction()

# treerecon_module(NAME DEPS dep...): static library treerecon_NAME (alias treerecon::NAME)
# from src/NAME/*.cpp, public headers in include/treerecon/NAME/.
function(treerecon_module name)
  cmake_parse_arguments(ARG "" "" "DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/src/${name}/*.cpp)
  if(NOT sources)
    message(STATUS "treerecon: module ${name} has no sources yet; skipped")
    return()
  endif()
  add_library(treerecon_${name} STATIC ${sources})
  add_library(treerecon::${name} ALIAS treerecon_${name})
  target_include_directories(treerecon_${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                               PRIVATE ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(treerecon_${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_definitions(treerecon_${name} PUBLIC TREERECON_VERSION="${PROJECT_VERSION}")
  set_target_properties(treerecon_${name} PROPERTIES POSITION_INDEPENDENT_CODE ON EXPORT_NAME ${name})
  treerecon_warnings(treerecon_${name})
  treerecon_sanitize(treerecon_${name})
  set_property(GLOBAL APPEND PROPERTY TREERECON_MODULES treerecon::${name})
  install(TARGETS treerecon_${name} EXPORT treereconTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
endfunction()
