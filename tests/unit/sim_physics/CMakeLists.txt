# Tests of sb_sim_physics.
