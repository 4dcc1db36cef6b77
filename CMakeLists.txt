cmake_minimum_required(VERSION 3.25)
project(suturebox VERSION 0.1.0 LANGUAGES CXX)

# suturebox: rig control software for autonomous suture tail-shortening.
# See docs/architecture.md for what each folder holds.

option(SUTUREBOX_WITH_OPENCV "Build the OpenCV-dependent libraries, the suturebox binary and their tests" ON)
option(SUTUREBOX_WITH_SIM "Build the simulated rig (hal/sim): physics, renderer, simulated arm" ON)
option(SUTUREBOX_BUILD_TESTS "Build the Catch2 tests" ON)
option(SUTUREBOX_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

# The suturebox binary and the benchmarks carry the simulated rig (`sim`,
# the render/physics figures), so they need it.
if(SUTUREBOX_WITH_OPENCV AND NOT SUTUREBOX_WITH_SIM)
  message(FATAL_ERROR "SUTUREBOX_WITH_OPENCV=ON builds the suturebox binary, which needs SUTUREBOX_WITH_SIM=ON")
endif()

include(SutureboxWarnings)
include(SutureboxDependencies)

if(SUTUREBOX_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
  # Compressed debug sections: the sanitized tree's test and tool binaries
  # carry full debug information, and the tree once filled a CI machine's
  # disk (2.8 GB after its tests; 2.1 GB compressed). ASan's reports and
  # gdb read them as before.
  add_compile_options(-gz)
  add_link_options(-gz)
endif()

# Floating point rounded as written: no fused multiply-add contraction,
# which GCC does by default where the target has FMA (aarch64 has it, the
# x86-64 baseline does not, so there this changes nothing). The same input
# then gives the same arithmetic on the x86-64 development machines and an
# aarch64 rig computer. With contraction the simulated thread under a pull
# took another path on aarch64 and stretched 3.4% (test_sim_rig "needle end
# follows the arm", built for aarch64 with SUTUREBOX_WITH_SIM=ON).
add_compile_options(-ffp-contract=off)

# In debug builds Eigen asserts on any heap allocation inside sb::NoHeapScope.
add_compile_definitions($<$<CONFIG:Debug>:EIGEN_RUNTIME_NO_MALLOC>)

# OpenCV-free libraries: these must cross-compile for aarch64.
add_subdirectory(src/core)
add_subdirectory(src/diagnostics)
add_subdirectory(src/nurbs)
add_subdirectory(src/geometry)
add_subdirectory(src/tracing)
add_subdirectory(src/reconstruction)
add_subdirectory(src/tracking)
add_subdirectory(hal)
add_subdirectory(src/runtime)
add_subdirectory(src/tailshorten)
add_subdirectory(src/operator)
if(SUTUREBOX_WITH_SIM)
  add_subdirectory(hal/sim)
endif()

if(SUTUREBOX_WITH_OPENCV)
  add_subdirectory(src/config)
  add_subdirectory(src/io)
  add_subdirectory(src/camera)
  add_subdirectory(src/detection)
  add_subdirectory(src/perception)
  add_subdirectory(bench)
  add_subdirectory(firmware_like)
endif()

if(SUTUREBOX_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
