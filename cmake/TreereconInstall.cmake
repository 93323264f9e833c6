# The installed package for embedders (docs/embedding.md): `cmake --install BUILD --prefix P`
# gives P/include/treerecon/**, the module libraries and P/lib/cmake/treerecon/, so a project
# writes `find_package(treerecon)` and links `treerecon::treerecon` (every module) or one module
# (`treerecon::cloud`, ...). The executable is called treerecon too, so the umbrella target's
# in-tree name is treerecon_all, exported as treerecon::treerecon.
include(CMakePackageConfigHelpers)

get_property(treerecon_modules GLOBAL PROPERTY TREERECON_MODULES)
add_library(treerecon_all INTERFACE)
add_library(treerecon::treerecon ALIAS treerecon_all)
target_link_libraries(treerecon_all INTERFACE ${treerecon_modules})
set_target_properties(treerecon_all PROPERTIES EXPORT_NAME treerecon)

# The two INTERFACE helpers the modules link (OpenCV core/imgproc, OpenSubdiv) are part of the
# export: they hold absolute paths of the Debian libraries found at configure time.
install(TARGETS treerecon_all treerecon_opencv treerecon_opensubdiv EXPORT treereconTargets)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/treerecon DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# With OpenCVConfig.cmake (libopencv-dev) the helper links OpenCV's imported targets, which the
# installed package must find again; without it the paths are plain files.
if(OpenCV_FOUND)
  set(TREERECON_CONFIG_OPENCV "find_dependency(OpenCV 4 COMPONENTS core imgproc)")
else()
  set(TREERECON_CONFIG_OPENCV "")
endif()
set(treerecon_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/treerecon)
install(EXPORT treereconTargets NAMESPACE treerecon:: DESTINATION ${treerecon_cmake_dir})
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/treereconConfig.cmake.in
                              ${CMAKE_CURRENT_BINARY_DIR}/treereconConfig.cmake
                              INSTALL_DESTINATION ${treerecon_cmake_dir})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/treereconConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/treereconConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/treereconConfigVersion.cmake
        DESTINATION ${treerecon_cmake_dir})
