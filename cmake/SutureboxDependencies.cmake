# The product's dependencies, and nothing else: Eigen, OpenCV core/imgproc/dnn
# (calib3d for tests only, as an oracle), Catch2 for tests, SocketCAN headers
# from the kernel's linux-libc-dev.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)

if(SUTUREBOX_WITH_OPENCV)
  # Debian splits OpenCV into per-module -dev packages; the CMake config file
  # only comes with the full libopencv-dev (which would drag in highgui, viz,
  # ...). So the few modules we allow are found one by one, which also makes
  # it impossible for product code to link anything else by accident.
  find_path(SB_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
  find_path(SB_OPENCV_ARCH_INCLUDE_DIR opencv2/cvconfig.h
    PATHS /usr/include/${CMAKE_LIBRARY_ARCHITECTURE} PATH_SUFFIXES opencv4)
  foreach(module core imgproc dnn calib3d)
    find_library(SB_OPENCV_${module}_LIBRARY opencv_${module})
    if(SB_OPENCV_${module}_LIBRARY)
      add_library(sb_opencv_${module} UNKNOWN IMPORTED)
      set_target_properties(sb_opencv_${module} PROPERTIES IMPORTED_LOCATION "${SB_OPENCV_${module}_LIBRARY}")
      target_include_directories(sb_opencv_${module} SYSTEM INTERFACE ${SB_OPENCV_INCLUDE_DIR})
      if(SB_OPENCV_ARCH_INCLUDE_DIR)
        target_include_directories(sb_opencv_${module} SYSTEM INTERFACE ${SB_OPENCV_ARCH_INCLUDE_DIR})
      endif()
      add_library(opencv::${module} ALIAS sb_opencv_${module})
    elseif(NOT module STREQUAL "calib3d" OR SUTUREBOX_BUILD_TESTS)
      # calib3d is the tests' oracle for our own rectification: without it
      # that agreement check would silently not run.
      message(FATAL_ERROR "OpenCV module ${module} not found: run tools/setup-debian.sh")
    endif()
  endforeach()
endif()

if(SUTUREBOX_BUILD_TESTS)
  find_package(Catch2 2.13 REQUIRED)
  include(Catch)
endif()
