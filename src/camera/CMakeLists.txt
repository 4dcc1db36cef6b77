# sb_camera: the rig's stereo camera driver (issue 7): the ZED Mini as a UVC
# camera (V4L2 mmap streaming, YUYV side by side), split and converted,
# rectified with maps built at start-up, behind hal::StereoCamera; the
# ZED's SN<serial>.conf calibration. Tested through the FrameSource seam.
# Beside it: the replay of a recorded sequence, and the recording camera
# (any camera's good frames copied into a ring, for `run --record`).
add_library(sb_camera STATIC yuyv.cpp v4l2_source.cpp zed_camera.cpp zed_conf.cpp replay_camera.cpp recording_camera.cpp)
target_include_directories(sb_camera PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_camera PUBLIC sb::core sb::hal sb::geometry sb::io opencv::core PRIVATE sb::warnings)
add_library(sb::camera ALIAS sb_camera)
