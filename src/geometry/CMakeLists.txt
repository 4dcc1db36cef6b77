# sb_geometry: rotations, OpenCV-compatible lens distortion, zero-disparity
# stereo rectification and rectified stereo projection/triangulation.
# Eigen and sb::core only (no OpenCV), so it cross-compiles for the rig.
add_library(sb_geometry STATIC
  rotation.cpp
  distortion.cpp
  stereo_rectify.cpp
  rectified_stereo.cpp
  rectify_map.cpp)
target_include_directories(sb_geometry PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_geometry PUBLIC sb::core Eigen3::Eigen PRIVATE sb::warnings)
add_library(sb::geometry ALIAS sb_geometry)
