# sb_sim_physics: the simulated suture thread (XPBD rod with friction,
# self contact and the wound), and its initial layouts. See thread_physics.hpp.
add_library(sb_sim_physics STATIC thread_physics.cpp thread_layout.cpp)
target_link_libraries(sb_sim_physics PUBLIC sb::sim_world sb::core PRIVATE sb::warnings)
add_library(sb::sim_physics ALIAS sb_sim_physics)
