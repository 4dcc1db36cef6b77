# sb_sim_rig: the simulated rig assembled (arm + thread + renderer on one
# time line) and its StereoCamera backend. See sim_rig.hpp.
add_library(sb_sim_rig STATIC sim_rig.cpp wall_time_rig.cpp)
find_package(Threads REQUIRED)
target_link_libraries(sb_sim_rig PUBLIC sb::sim_physics sb::sim_render sb::sim_arm sb::hal Threads::Threads PRIVATE sb::warnings)
add_library(sb::sim_rig ALIAS sb_sim_rig)
