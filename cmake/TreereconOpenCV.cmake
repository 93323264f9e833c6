# OpenCV core + imgproc as one target, treerecon_opencv (image files go through stb instead of
# imgcodecs, whose 120+ shared libraries cost every command 35 MB of memory at start-up).
# OpenCVConfig.cmake ships only in the big libopencv-dev meta package; CI installs just
# libopencv-{core,imgproc,imgcodecs}-dev (imgcodecs only for tests and benchmarks, which
# write fixtures with cv::imwrite: treerecon_opencv_codecs), so without the config we find headers and libraries.
find_package(OpenCV 4 QUIET COMPONENTS core imgproc imgcodecs)
add_library(treerecon_opencv INTERFACE)
if(OpenCV_FOUND)
  target_link_libraries(treerecon_opencv INTERFACE opencv_core opencv_imgproc)
  target_include_directories(treerecon_opencv SYSTEM INTERFACE ${OpenCV_INCLUDE_DIRS})
else()
  find_path(TREERECON_OPENCV_INCLUDE opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  foreach(c core imgproc imgcodecs)
    find_library(TREERECON_OPENCV_${c} opencv_${c} REQUIRED)
  endforeach()
  target_link_libraries(treerecon_opencv INTERFACE ${TREERECON_OPENCV_core} ${TREERECON_OPENCV_imgproc})
  target_include_directories(treerecon_opencv SYSTEM INTERFACE ${TREERECON_OPENCV_INCLUDE})
  message(STATUS "treerecon: OpenCV from ${TREERECON_OPENCV_INCLUDE} (no OpenCVConfig.cmake)")
endif()

# For tests and benchmarks only (never the library or the CLI).
add_library(treerecon_opencv_codecs INTERFACE)
if(OpenCV_FOUND)
  target_link_libraries(treerecon_opencv_codecs INTERFACE opencv_imgcodecs treerecon_opencv)
else()
  target_link_libraries(treerecon_opencv_codecs INTERFACE ${TREERECON_OPENCV_imgcodecs} treerecon_opencv)
endif()
