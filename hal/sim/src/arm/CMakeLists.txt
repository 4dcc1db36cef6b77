# sb_sim_arm: filled in by the sim arm work.
