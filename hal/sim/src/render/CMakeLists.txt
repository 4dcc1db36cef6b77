# sb_sim_render: filled in by the sim render work.
