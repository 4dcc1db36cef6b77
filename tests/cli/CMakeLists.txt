# Tests of the suturebox binary as a user runs it: exit codes, messages that
# name the file and the key, and bit-for-bit determinism of the main job.
set(SB_EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/expect.sh)
set(SB_BIN $<TARGET_FILE:suturebox>)
set(SB_DATA ${PROJECT_SOURCE_DIR}/tests/data)
set(SB_RIG ${PROJECT_SOURCE_DIR}/firmware_like/config/rig.yml)
set(SB_OUT ${CMAKE_CURRENT_BINARY_DIR}/out)

function(sb_cli_test name rc regex)
  add_test(NAME cli:${name} COMMAND ${SB_EXPECT} ${rc} ${regex} -- ${ARGN})
endfunction()

foreach(cmd calib check-seq demo sim bench version)
  sb_cli_test(help_lists_${cmd} 0 "^  ${cmd} " ${SB_BIN} --help)
  sb_cli_test(${cmd}_has_own_help 0 "usage: suturebox ${cmd}" ${SB_BIN} ${cmd} --help)
endforeach()
sb_cli_test(unknown_command 2 "unknown command 'fly'" ${SB_BIN} fly)
sb_cli_test(no_command 2 "usage: suturebox <command>" ${SB_BIN})

sb_cli_test(calib_zed_mini 0 "baseline: 0\\.06" ${SB_BIN} calib ${SB_DATA}/calib/zed_mini_raw.yml --units m)
sb_cli_test(calib_missing_keys 2 "calib_missing_keys\\.yml: [A-Z]" ${SB_BIN} calib ${SB_DATA}/config/calib_missing_keys.yml)
sb_cli_test(calib_no_file 2 "nonexistent\\.yml" ${SB_BIN} calib ${SB_DATA}/nonexistent.yml)
sb_cli_test(calib_bad_units 2 "--units must be m, cm or mm" ${SB_BIN} calib ${SB_DATA}/calib/zed_mini_raw.yml --units inch)

sb_cli_test(check_seq_lab_raw 0 "frames: 2" ${SB_BIN} check-seq ${SB_DATA}/sequences/lab_raw_64x48)
sb_cli_test(check_seq_missing 2 "sequences/does_not_exist" ${SB_BIN} check-seq ${SB_DATA}/sequences/does_not_exist)

sb_cli_test(demo_alpha_not_a_number 2 "rig_alpha_not_a_number\\.yml: stereo\\.match_alpha_px: not a number" ${SB_BIN} demo --config ${SB_DATA}/config/rig_alpha_not_a_number.yml --out ${SB_OUT}/bad)
sb_cli_test(demo_too_many_control_points 2 "rig_too_many_control_points\\.yml: nurbs\\.control_points: 64 is outside" ${SB_BIN} demo --config ${SB_DATA}/config/rig_too_many_control_points.yml --out ${SB_OUT}/bad)
sb_cli_test(demo_missing_key 2 "rig_missing_beta\\.yml: stereo\\.match_beta: missing" ${SB_BIN} demo --config ${SB_DATA}/config/rig_missing_beta.yml --out ${SB_OUT}/bad)
sb_cli_test(demo_bad_seed 2 "usage: suturebox demo" ${SB_BIN} demo --seed many)

# The main job passes, and the same seed gives the same files bit for bit.
sb_cli_test(demo_run_a 0 "demo: PASS" ${SB_BIN} demo --config ${SB_RIG} --out ${SB_OUT}/demo_a --frames 4 --seed 7)
sb_cli_test(demo_run_b 0 "demo: PASS" ${SB_BIN} demo --config ${SB_RIG} --out ${SB_OUT}/demo_b --frames 4 --seed 7)
set_tests_properties(cli:demo_run_a PROPERTIES FIXTURES_SETUP demo_a)
set_tests_properties(cli:demo_run_b PROPERTIES FIXTURES_SETUP demo_b)
sb_cli_test(demo_output_is_a_valid_sequence 0 "frames: 4" ${SB_BIN} check-seq ${SB_OUT}/demo_a/sequence)
set_tests_properties(cli:demo_output_is_a_valid_sequence PROPERTIES FIXTURES_REQUIRED demo_a)
foreach(file result.yml sequence/sequence.yml sequence/calib.yml sequence/000003_L.ppm sequence/000003_R.ppm sequence/000003_det_L.pgm)
  string(REPLACE "/" "_" tag ${file})
  add_test(NAME cli:demo_deterministic_${tag}
           COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/demo_a/${file} ${SB_OUT}/demo_b/${file})
  set_tests_properties(cli:demo_deterministic_${tag} PROPERTIES FIXTURES_REQUIRED "demo_a;demo_b")
endforeach()

# The simulated rig's generator: bad usage is refused with a reason, a
# generated sequence is valid in the interchange format (the UV images
# included), and the same seed gives the same files bit for bit.
sb_cli_test(sim_unknown_scenario 2 "unknown scenario 'dance'" ${SB_BIN} sim generate --scenario dance --seed 1 --out ${SB_OUT}/bad)
sb_cli_test(sim_generate_needs_out 2 "usage: suturebox sim generate" ${SB_BIN} sim generate --scenario tiers --seed 1)
sb_cli_test(sim_generate_bad_seed 2 "--seed must be a non-negative integer" ${SB_BIN} sim generate --scenario tiers --seed -3 --out ${SB_OUT}/bad)
sb_cli_test(sim_generate_bad_frames 2 "--frames must be an integer" ${SB_BIN} sim generate --scenario tiers --seed 1 --frames 0 --out ${SB_OUT}/bad)
sb_cli_test(sim_generate_bad_fps 2 "--fps must be a number" ${SB_BIN} sim generate --scenario tracking-noloop --seed 1 --fps fast --out ${SB_OUT}/bad)
sb_cli_test(sim_unknown_subcommand 2 "unknown subcommand 'fly'" ${SB_BIN} sim fly)

# The digest of this sequence is pinned: it is the same in the debug and the
# release build (the simulator's floating point does not depend on the
# optimisation level), so a change that alters what the simulator produces
# shows here, and its commit must say why and pin the new digest.
sb_cli_test(sim_tiers_a 0 "digest 00e97bdf61e7c8a6" ${SB_BIN} sim generate --scenario tiers --seed 2 --frames 4 --out ${SB_OUT}/sim_a)
sb_cli_test(sim_tiers_b 0 "tier 4  facing_up" ${SB_BIN} sim generate --scenario tiers --seed 2 --frames 4 --out ${SB_OUT}/sim_b)
set_tests_properties(cli:sim_tiers_a PROPERTIES FIXTURES_SETUP sim_a)
set_tests_properties(cli:sim_tiers_b PROPERTIES FIXTURES_SETUP sim_b)
sb_cli_test(sim_tiers_is_a_valid_sequence 0 "frames: 4" ${SB_BIN} check-seq ${SB_OUT}/sim_a)
set_tests_properties(cli:sim_tiers_is_a_valid_sequence PROPERTIES FIXTURES_REQUIRED sim_a)
foreach(file sequence.yml calib.yml 000003_L.ppm 000003_R.ppm 000002_uv_L.ppm 000001_gt_R.pgm)
  add_test(NAME cli:sim_deterministic_${file}
           COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/sim_a/${file} ${SB_OUT}/sim_b/${file})
  set_tests_properties(cli:sim_deterministic_${file} PROPERTIES FIXTURES_REQUIRED "sim_a;sim_b")
endforeach()
foreach(scenario tracking-noloop tracking-oneloop tailshorten)
  sb_cli_test(sim_${scenario} 0 "digest [0-9a-f]+" ${SB_BIN} sim generate --scenario ${scenario} --seed 1 --frames 3 --no-uv --out ${SB_OUT}/sim_${scenario})
  set_tests_properties(cli:sim_${scenario} PROPERTIES FIXTURES_SETUP sim_${scenario})
  sb_cli_test(sim_${scenario}_is_a_valid_sequence 0 "frames: 3" ${SB_BIN} check-seq ${SB_OUT}/sim_${scenario})
  set_tests_properties(cli:sim_${scenario}_is_a_valid_sequence PROPERTIES FIXTURES_REQUIRED sim_${scenario})
endforeach()
# The hardness check of issue 3 on a small set (2 scenes per tier): the
# best-tuned HSV threshold stays at or below IoU 0.3 on the facing-up tiers.
sb_cli_test(sim_hardness_facing_up 0 "facing-up tiers pass the hardness check" ${SB_BIN} sim hardness --seed 1 --per-tier 2)
