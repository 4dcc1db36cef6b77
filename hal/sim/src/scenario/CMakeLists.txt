# sb_sim_scenario: what the scenario generator needs around the physics and
# the renderer (layouts, projection, tier checks) and the scenario scripts.
add_library(sb_sim_scenario STATIC scenario_layout.cpp scenarios.cpp)
target_link_libraries(sb_sim_scenario PUBLIC sb::sim_world sb::sim_rig PRIVATE sb::warnings)
add_library(sb::sim_scenario ALIAS sb_sim_scenario)
