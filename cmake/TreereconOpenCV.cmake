# OpenCV core + imgproc + imgcodecs as one target, treerecon_opencv.
# OpenCVConfig.cmake ships only in the big libopencv-dev meta package; CI installs just
# libopencv-{core,imgproc,imgcodecs}-dev, so without the config we find headers and libraries.
find_package(OpenCV 4 QUIET COMPONENTS core imgproc imgcodecs)
add_library(treerecon_opencv INTERFACE)
if(OpenCV_FOUND)
  target_link_libraries(treerecon_opencv INTERFACE ${OpenCV_LIBS})
  target_include_directories(treerecon_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
else()
  find_path(TREERECON_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(c core imgproc imgcodecs)
    find_library(TREERECON_OPENCV_${c} opencv_${c} REQUIRED)
    target_link_libraries(treerecon_opencv INTERFACE ${TREERECON_OPENCV_${c}})
  endforeach()
  target_include_directories(treerecon_opencv SYSTEM INTERFACE ${TREERECON_OPENCV_INCLUDE})
  message(STATUS "treerecon: OpenCV from ${TREERECON_OPENCV_INCLUDE} (no OpenCVConfig.cmake)")
endif()
