sb_add_test(test_sim_rig SOURCES test_sim_rig.cpp LIBS sb::sim_rig sb::sim_scenario sb::runtime sb::alloc_counter)
