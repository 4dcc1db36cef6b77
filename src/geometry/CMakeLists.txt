# sb_geometry: rotations, OpenCV-compatible lens distortion, zero-disparity
# stereo rectification and rectified stereo projection/triangulation.
# Eigen and sb::core only (no OpenCV), so it cross-compiles for the rig.
add_library(sb_geometry STATIC
  rotation.cpp
  distortion.cpp
  stereo_rectify.cpp
  rectified_stereo.cpp
  rectify_map.cpp
  reference_rigs.cpp)
target_include_directories(sb_geometry PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_geometry PUBLIC sb::core Eigen3::Eigen PRIVATE sb::warnings)
add_library(sb::geometry ALIAS sb_geometry)

# stereo_rectify.cpp reproduces OpenCV's float32 roundings of the undistorted
# image corners, so that our rectification agrees with cv::stereoRectify to
# 1e-9 (a float rounding that flips moves the principal point by ~1e-5 px,
# 1.7e-8 relative). That needs the exact sequence of double operations before
# each rounding; measured with g++ 12: -O0, -O1 and -O3 -fno-tree-vectorize
# agree with OpenCV bit for bit, -O2/-O3 with the auto-vectorizer do not.
# The file is a one-off start-up computation, so nothing is lost.
set_source_files_properties(stereo_rectify.cpp PROPERTIES COMPILE_OPTIONS -fno-tree-vectorize)
