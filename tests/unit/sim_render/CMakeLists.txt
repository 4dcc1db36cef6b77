# Tests of sb_sim_render.
sb_add_test(test_sim_render SOURCES test_sim_render.cpp LIBS sb::sim_render sb::alloc_counter)
