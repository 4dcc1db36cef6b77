# sb_sim_physics: filled in by the sim physics work.
