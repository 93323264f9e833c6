cmake_minimum_required(VERSION 3.25)
project(treerecon VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "" FORCE)
endif()

option(TREERECON_BUILD_TESTS "Build the GoogleTest suite" ON)
option(TREERECON_BUILD_BENCH "Build the Google Benchmark binaries" OFF)
option(TREERECON_BUILD_FUZZ "Build libFuzzer targets (clang only)" OFF)
option(TREERECON_BUILD_PYTHON "Build the Python module (needs python3-pybind11 and python3-dev)" ON)
option(TREERECON_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(GNUInstallDirs)
include(TreereconHelpers)

# Dependencies: Debian packages only (scripts/setup-deps.sh).
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nanoflann REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(TinyGLTF REQUIRED)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
find_package(embree 3 REQUIRED)
find_package(Qhull REQUIRED)  # libqhull-dev: 3D convex hulls (crown volume)
include(TreereconOpenCV)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# Fuzzing: instrument every module (coverage + ASan/UBSan), not only the fuzz executables.
if(TREERECON_BUILD_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Modules, in dependency order. One static library per folder under src/.
treerecon_module(core DEPS Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
treerecon_module(io DEPS treerecon::core TinyGLTF::TinyGLTF TBB::tbb)
treerecon_module(mesh DEPS treerecon::core TBB::tbb)
treerecon_module(image DEPS treerecon::core treerecon_opencv)
treerecon_module(sdf DEPS treerecon::core treerecon::image TBB::tbb)
treerecon_module(cloud DEPS treerecon::core TBB::tbb nanoflann::nanoflann)
treerecon_module(skeleton DEPS treerecon::core treerecon::cloud)
treerecon_module(growth DEPS treerecon::core)
treerecon_module(eval DEPS treerecon::core treerecon::cloud treerecon::io treerecon::mesh treerecon::skeleton treerecon::image TBB::tbb
                 PRIVATE_DEPS Qhull::qhull_r)
treerecon_module(synth DEPS treerecon::core treerecon::io treerecon::mesh treerecon::image treerecon::sdf treerecon::growth treerecon::eval embree TBB::tbb)
include(TreereconOpenSubdiv)
treerecon_module(fit DEPS treerecon::core treerecon::cloud treerecon::skeleton treerecon::mesh treerecon::eval treerecon::growth TBB::tbb
                 PRIVATE_DEPS treerecon_opensubdiv)
include(GrowthPresets)
treerecon_embed_species(treerecon_growth ${CMAKE_CURRENT_SOURCE_DIR}/data/species)
include(EmbedBinary)
treerecon_embed_binary(treerecon_mesh ${CMAKE_CURRENT_SOURCE_DIR}/data/textures/bark.png bark_texture_png_data)
# One call per pipeline (include/treerecon/pipeline.h, issue #18): photo/mask/volume -> tree and
# scan -> tree, for the CLI, the viewer and embedders.
treerecon_module(pipeline DEPS treerecon::core treerecon::io treerecon::mesh treerecon::image treerecon::sdf
                 treerecon::cloud treerecon::skeleton treerecon::growth treerecon::eval treerecon::fit)
treerecon_module(view DEPS treerecon::pipeline treerecon::core treerecon::io treerecon::cloud treerecon::skeleton treerecon::sdf
                 treerecon::image treerecon::mesh treerecon::eval PkgConfig::HTTPLIB)
include(TreereconViewer)
treerecon_embed_viewer(treerecon_view)
include(TreereconInstall)

add_subdirectory(apps/treerecon)

if(TREERECON_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# The Python module (bindings/python): Debian's interpreter and pybind11; skipped when absent.
# After enable_testing(): its pytest and Blender tests are ctest tests.
if(TREERECON_BUILD_PYTHON AND NOT TREERECON_BUILD_FUZZ AND NOT TREERECON_SANITIZE)
  if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python 3 COMPONENTS Interpreter Development.Module)
  set(PYBIND11_FINDPYTHON ON)
  if(Python_FOUND)
    find_package(pybind11 CONFIG QUIET)
  endif()
  if(Python_FOUND AND pybind11_FOUND)
    set(TREERECON_PYTHON_INSTALL_DIR
        lib/python3/dist-packages CACHE STRING "Where `cmake --install` puts the Python module")
    add_subdirectory(bindings/python)
  else()
    message(STATUS "treerecon: Python module skipped (needs python3-dev and python3-pybind11)")
  endif()
endif()

if(TREERECON_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(TREERECON_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()
