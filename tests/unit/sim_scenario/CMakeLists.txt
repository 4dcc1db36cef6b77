sb_add_test(test_sim_scenario SOURCES test_scenario_layout.cpp test_scenarios.cpp LIBS sb::sim_scenario)
