# sb_sim_arm: the simulated dVRK PSM behind the RobotLink HAL interface
# (hal/sim/include/suturebox/sim/sim_psm.hpp).
add_library(sb_sim_arm STATIC psm_config.cpp psm_motion.cpp sim_psm.cpp)
target_link_libraries(sb_sim_arm PUBLIC sb::hal sb::sim_world sb::core PRIVATE sb::warnings)
add_library(sb::sim_arm ALIAS sb_sim_arm)
