# The simulated rig (in the spirit of ArduPilot's SITL): thread physics, the
# stereo renderer with its UV-light image, and the simulated PSM behind the
# RobotLink HAL interface. OpenCV-free; not part of what the rig computer
# runs, so the aarch64 preset leaves it out (SUTUREBOX_WITH_SIM=OFF).
# Optimised in every build type: the simulator is the test bench, not the
# code under test, and a -O0 Eigen physics step is ~30x slower (a debug CI
# run would spend minutes settling threads). Sanitizers stay on in the
# debug preset; results are bit-identical to the release build's (checked
# by the generator's digest).
add_compile_options($<$<CONFIG:Debug>:-O2>)

add_library(sb_sim_world INTERFACE)
target_include_directories(sb_sim_world INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sb_sim_world INTERFACE sb::core)
add_library(sb::sim_world ALIAS sb_sim_world)

add_subdirectory(src/physics)
add_subdirectory(src/render)
add_subdirectory(src/arm)
add_subdirectory(src/scenario)
add_subdirectory(src/rig)
