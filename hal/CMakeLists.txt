# sb_hal: the hardware abstraction interfaces (camera, robot link, clock,
# watchdog) and the backends that need no OpenCV, the dry-run arm of a
# replay among them. No OpenCV here, so the drivers cross-compile for the
# rig's ARM boards.
add_library(sb_hal STATIC src/monotonic_clock.cpp src/linux_watchdog.cpp src/dry_run_link.cpp src/link_lock.cpp src/can/dvrk_protocol.cpp src/can/socketcan_transport.cpp src/can/dvrk_can_link.cpp)
target_include_directories(sb_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sb_hal PUBLIC sb::core PRIVATE sb::warnings)
add_library(sb::hal ALIAS sb_hal)

# The robot link's rig driver speaks SocketCAN; its kernel headers are a
# product dependency, so a toolchain without them fails here, not later.
include(CheckIncludeFileCXX)
check_include_file_cxx(linux/can.h SB_HAVE_LINUX_CAN_H)
check_include_file_cxx(linux/can/raw.h SB_HAVE_LINUX_CAN_RAW_H)
if(NOT SB_HAVE_LINUX_CAN_H OR NOT SB_HAVE_LINUX_CAN_RAW_H)
  message(FATAL_ERROR "SocketCAN headers (linux/can.h, linux/can/raw.h) not found: run tools/setup-debian.sh (linux-libc-dev)")
endif()
