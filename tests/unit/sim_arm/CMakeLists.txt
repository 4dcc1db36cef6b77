# Tests of sb_sim_arm.
