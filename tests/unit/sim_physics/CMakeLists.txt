# Tests of sb_sim_physics (the simulated suture thread).
sb_add_test(test_sim_physics
  SOURCES
    test_thread_physics.cpp
  LIBS sb::sim_physics sb::alloc_counter)
