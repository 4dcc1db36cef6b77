# sb_hal: the hardware abstraction interfaces (camera, robot link, clock,
# watchdog). Drivers live beside them in later work. No OpenCV.
add_library(sb_hal INTERFACE)
target_include_directories(sb_hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sb_hal INTERFACE sb::core)
add_library(sb::hal ALIAS sb_hal)
