# Tests of sb_sim_render.
