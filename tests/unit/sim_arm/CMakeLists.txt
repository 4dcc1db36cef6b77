# Tests of sb_sim_arm (the simulated PSM).
sb_add_test(test_sim_arm
  SOURCES test_psm_motion.cpp test_sim_psm.cpp test_psm_faults.cpp
  LIBS sb::sim_arm sb::alloc_counter)
