# OpenSubdiv (Debian libosd-dev): its CMake package config references libosdCPU.a, which the
# Debian package does not ship, so find_package(OpenSubdiv) fails. Find the shared library and
# headers directly instead; the Far API (topology refiner, primvar refiner) is all we use.
find_path(TREERECON_OSD_INCLUDE_DIR opensubdiv/far/topologyRefiner.h REQUIRED)
find_library(TREERECON_OSD_CPU_LIBRARY NAMES osdCPU REQUIRED)
add_library(treerecon_opensubdiv INTERFACE)
target_include_directories(treerecon_opensubdiv SYSTEM INTERFACE ${TREERECON_OSD_INCLUDE_DIR})
target_link_libraries(treerecon_opensubdiv INTERFACE ${TREERECON_OSD_CPU_LIBRARY})
