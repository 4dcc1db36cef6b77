# sb_hal: the hardware abstraction interfaces (camera, robot link, clock,
# watchdog) and the backends that need no OpenCV. No OpenCV here, so the
# drivers cross-compile for the rig's ARM boards.
add_library(sb_hal STATIC src/monotonic_clock.cpp)
target_include_directories(sb_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sb_hal PUBLIC sb::core PRIVATE sb::warnings)
add_library(sb::hal ALIAS sb_hal)
