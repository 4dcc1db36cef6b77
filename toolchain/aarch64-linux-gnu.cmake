# Cross-compilation for 64-bit ARM rig computers with Debian's
# g++-aarch64-linux-gnu. Only the OpenCV-free libraries are built this way
# (the aarch64 preset sets SUTUREBOX_WITH_OPENCV=OFF). Eigen and Catch2 are
# header-only, so the host's copies serve the target too.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)

# Target libraries and headers come from the cross sysroot; header-only
# packages (Eigen's and Catch2's CMake config files) from the host.
set(CMAKE_FIND_ROOT_PATH /usr/aarch64-linux-gnu)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

# Lets `ctest` run the cross-built tests under qemu-user where it is installed.
find_program(SB_QEMU_AARCH64 qemu-aarch64 qemu-aarch64-static)
if(SB_QEMU_AARCH64)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${SB_QEMU_AARCH64} -L /usr/aarch64-linux-gnu)
endif()
