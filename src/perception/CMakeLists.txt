# sb_perception: the perception rate group's task (issue 7): the camera HAL,
# the detector (module 1), the tracker (modules 2-4) and the safety
# supervisor's perception checks inside the fixed-rate loop. OpenCV (through
# sb::detection), so it sits beside the detector, not in src/runtime.
add_library(sb_perception STATIC perception_task.cpp)
target_include_directories(sb_perception PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_perception PUBLIC sb::core sb::hal sb::runtime sb::tracking sb::detection PRIVATE sb::warnings)
add_library(sb::perception ALIAS sb_perception)
