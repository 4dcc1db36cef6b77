# Tests of the suturebox binary as a user runs it: exit codes, messages that
# name the file and the key, and bit-for-bit determinism of the main job.
set(SB_EXPECT ${CMAKE_CURRENT_SOURCE_DIR}/expect.sh)
set(SB_IN_ORDER ${CMAKE_CURRENT_SOURCE_DIR}/in-order.sh)
set(SB_BIN $<TARGET_FILE:suturebox>)
set(SB_DATA ${PROJECT_SOURCE_DIR}/tests/data)
set(SB_RIG ${PROJECT_SOURCE_DIR}/firmware_like/config/rig.yml)
set(SB_UV_LABELS ${PROJECT_SOURCE_DIR}/firmware_like/config/uv-labels.yml)
set(SB_OUT ${CMAKE_CURRENT_BINARY_DIR}/out)

function(sb_cli_test name rc regex)
  add_test(NAME cli:${name} COMMAND ${SB_EXPECT} ${rc} ${regex} -- ${ARGN})
endfunction()

# sb_cli_expect(<name> RC <rc> MATCH <regex>... COMMAND <command>...): the
# output must have a line matching each regex.
function(sb_cli_expect name)
  cmake_parse_arguments(ARG "" "RC" "MATCH;COMMAND" ${ARGN})
  add_test(NAME cli:${name} COMMAND ${SB_EXPECT} ${ARG_RC} ${ARG_MATCH} -- ${ARG_COMMAND})
endfunction()

foreach(cmd calib check-seq demo sim label detect reconstruct track eval bench jitter run version)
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
sb_cli_test(sim_tiers_a 0 "digest 6df6201817ae03b1" ${SB_BIN} sim generate --scenario tiers --seed 2 --frames 4 --out ${SB_OUT}/sim_a)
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
# Their digests are pinned too (see above), and what docs/simulator.md
# promises of each is checked: frames 0.2 s apart (5 fps), the no-loop
# trajectory never crossing itself, the one-loop one crossing.
set(SB_SIM_DIGEST_tracking-noloop f7f818130eacb0f3)
set(SB_SIM_DIGEST_tracking-oneloop acc642cda16b0f65)
set(SB_SIM_DIGEST_tailshorten 5c2b085c6cf87ee4)
set(SB_SIM_PROMISE_tracking-noloop "frame   2  t=   3\\.400 s  tier 1  [a-z_]+  crossings 0")
set(SB_SIM_PROMISE_tracking-oneloop "frame   0  t=   3\\.000 s  tier [2-4]  [a-z_]+  crossings [1-9]")
set(SB_SIM_PROMISE_tailshorten "frame   2  t=   1\\.900 s  tier 1 ")
foreach(scenario tracking-noloop tracking-oneloop tailshorten)
  sb_cli_expect(sim_${scenario} RC 0
    MATCH "^digest ${SB_SIM_DIGEST_${scenario}}$" "${SB_SIM_PROMISE_${scenario}}"
    COMMAND ${SB_BIN} sim generate --scenario ${scenario} --seed 1 --frames 3 --no-uv --out ${SB_OUT}/sim_${scenario})
  set_tests_properties(cli:sim_${scenario} PROPERTIES FIXTURES_SETUP sim_${scenario})
  sb_cli_test(sim_${scenario}_is_a_valid_sequence 0 "frames: 3" ${SB_BIN} check-seq ${SB_OUT}/sim_${scenario})
  set_tests_properties(cli:sim_${scenario}_is_a_valid_sequence PROPERTIES FIXTURES_REQUIRED sim_${scenario})
endforeach()
# The hardness check of issue 3 on a small set (2 scenes per tier): the
# best-tuned HSV threshold stays at or below IoU 0.3 on the facing-up tiers.
sb_cli_test(sim_hardness_facing_up 0 "facing-up tiers pass the hardness check" ${SB_BIN} sim hardness --seed 1 --per-tier 2)

# Module 1 (issue 4): LUV labels from the generated sequence's UV images,
# good enough to train on (IoU >= 0.6 against the exact masks on these four
# frames; the full dataset's figure is in models/MODEL_CARD.md); the label
# tool refuses a sequence without UV images, a bad config, and writing over
# its source.
sb_cli_test(label_sim_tiers 0 "overall  images     8  IoU 0\\.([6-9])" ${SB_BIN} label ${SB_OUT}/sim_a --config ${SB_UV_LABELS} --out ${SB_OUT}/label_a --json ${SB_OUT}/label_a.json)
set_tests_properties(cli:label_sim_tiers PROPERTIES FIXTURES_REQUIRED sim_a FIXTURES_SETUP label_a)
sb_cli_test(label_output_is_a_valid_sequence 0 "frames: 4" ${SB_BIN} check-seq ${SB_OUT}/label_a)
set_tests_properties(cli:label_output_is_a_valid_sequence PROPERTIES FIXTURES_REQUIRED label_a)
sb_cli_test(label_needs_uv 2 "has no uv_left/uv_right images" ${SB_BIN} label ${SB_OUT}/sim_tracking-noloop --config ${SB_UV_LABELS} --out ${SB_OUT}/bad_label)
set_tests_properties(cli:label_needs_uv PROPERTIES FIXTURES_REQUIRED sim_tracking-noloop)
sb_cli_test(label_bad_config 2 "uv_labels_bad_mode\\.yml: uv_labels\\.mode" ${SB_BIN} label ${SB_OUT}/sim_a --out ${SB_OUT}/bad_label --config ${SB_DATA}/config/uv_labels_bad_mode.yml)
sb_cli_test(label_refuses_own_source 2 "is the source sequence itself" ${SB_BIN} label ${SB_OUT}/sim_a --config ${SB_UV_LABELS} --out ${SB_OUT}/sim_a)
set_tests_properties(cli:label_bad_config cli:label_refuses_own_source PROPERTIES FIXTURES_REQUIRED sim_a)

# Detection over a sequence writes det_left/det_right maps that the reader
# accepts as recorded detections; a missing model is a clear start-up error.
sb_cli_test(detect_threshold 0 "detect: 4 frames" ${SB_BIN} detect ${SB_OUT}/sim_a --out ${SB_OUT}/det_thr --detector threshold --config ${SB_DATA}/config/detector_fixture.yml)
sb_cli_test(detect_network_fixture 0 "detect: 4 frames" ${SB_BIN} detect ${SB_OUT}/sim_a --out ${SB_OUT}/det_net --config ${SB_DATA}/config/detector_fixture.yml)
set_tests_properties(cli:detect_threshold cli:detect_network_fixture PROPERTIES FIXTURES_REQUIRED sim_a)
set_tests_properties(cli:detect_network_fixture PROPERTIES FIXTURES_SETUP det_net)
sb_cli_test(detect_output_has_detections 0 "recorded detections: 4 frames" ${SB_BIN} check-seq ${SB_OUT}/det_net)
set_tests_properties(cli:detect_output_has_detections PROPERTIES FIXTURES_REQUIRED det_net)
sb_cli_test(detect_missing_model 2 "no-such-model\\.yml" ${SB_BIN} detect ${SB_OUT}/sim_a --out ${SB_OUT}/bad_det --config ${SB_DATA}/config/detector_missing_model.yml)
sb_cli_test(detect_unknown_detector 2 "unknown detector 'magic'" ${SB_BIN} detect ${SB_OUT}/sim_a --out ${SB_OUT}/bad_det --detector magic --config ${SB_DATA}/config/detector_fixture.yml)
set_tests_properties(cli:detect_missing_model cli:detect_unknown_detector PROPERTIES FIXTURES_REQUIRED sim_a)
sb_cli_test(eval_detection_table 0 "HSV oracle \\(bound\\)" ${SB_BIN} eval detection ${SB_OUT}/sim_a --json ${SB_OUT}/eval_det.json --config ${SB_DATA}/config/detector_fixture.yml)
set_tests_properties(cli:eval_detection_table PROPERTIES FIXTURES_REQUIRED sim_a FIXTURES_SETUP eval_det)
sb_cli_test(eval_detection_json 0 "\"tier4\": \\{\"images\": 2" cat ${SB_OUT}/eval_det.json)
set_tests_properties(cli:eval_detection_json PROPERTIES FIXTURES_REQUIRED eval_det)
sb_cli_test(eval_needs_subcommand 2 "usage: suturebox eval detection" ${SB_BIN} eval)
# The committed model (models/thread-unet.yml, the product's detector.yml)
# loads and finds the thread on the generated tiers frames: overall IoU of at
# least 0.5 on these 8 images (the test set's figures are in models/MODEL_CARD.md).
set(SB_DETECTOR ${PROJECT_SOURCE_DIR}/firmware_like/config/detector.yml)
sb_cli_test(eval_detection_committed_model 0 "U-Net \\(network\\).*\\| [01]\\.[0-9][0-9]  [01]\\.[0-9][0-9]  0\\.[5-9][0-9] $" ${SB_BIN} eval detection ${SB_OUT}/sim_a --json ${SB_OUT}/eval_committed.json --config ${SB_DETECTOR})
set_tests_properties(cli:eval_detection_committed_model PROPERTIES FIXTURES_REQUIRED sim_a)

# eval reconstruction (issue 5): result.yml against the ground truth of its
# sequence, per tier (Table II). The demo's models score a small mean
# reprojection error and a high coverage on its own sequence (its frames are
# tier 1); mismatched or bad result files are refused naming the file and
# the frame; several SEQ --result pairs go into one table; the JSON is
# deterministic.
set(SB_EVAL_DATA ${SB_DATA}/eval)
set(SB_DEMO_SEQ ${SB_OUT}/demo_a/sequence)
sb_cli_test(eval_reconstruction_has_own_help 0 "usage: suturebox eval reconstruction SEQ --result RESULT\\.yml" ${SB_BIN} eval reconstruction --help)
sb_cli_test(eval_reconstruction_needs_result 2 "SEQ '.*sequence' needs its --result RESULT\\.yml after it" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --json ${SB_OUT}/eval_rec_bad.json)
sb_cli_test(eval_reconstruction_needs_json 2 "usage: suturebox eval reconstruction" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/demo_a/result.yml)
sb_cli_test(eval_reconstruction_missing_sequence 2 "sequences/does_not_exist" ${SB_BIN} eval reconstruction ${SB_DATA}/sequences/does_not_exist --result ${SB_EVAL_DATA}/result_3_frames.yml --json ${SB_OUT}/eval_rec_bad.json)
sb_cli_test(eval_reconstruction_bad_result 2 "result_not_a_result\\.yml: format: is \"suture-seq\", expected \"suture-result\"" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_EVAL_DATA}/result_not_a_result.yml --json ${SB_OUT}/eval_rec_bad.json)
sb_cli_test(eval_reconstruction_frame_count 2 "result_3_frames\\.yml: the result has 3 frames but .*demo_a/sequence/sequence\\.yml has 4: no result for frame index 3" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_EVAL_DATA}/result_3_frames.yml --json ${SB_OUT}/eval_rec_bad.json)
sb_cli_test(eval_reconstruction_frame_index 2 "result_wrong_index\\.yml: frames\\[3\\]: index 5, but frame 3 of .*sequence\\.yml has index 3" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_EVAL_DATA}/result_wrong_index.yml --json ${SB_OUT}/eval_rec_bad.json)
sb_cli_test(eval_reconstruction_allow_missing 0 "Rejected \\(frames\\) +\\| +4/4 " ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_EVAL_DATA}/result_3_frames.yml --json ${SB_OUT}/eval_rec_missing.json --allow-missing)
sb_cli_test(eval_reconstruction_demo_reprojection 0 "Mean reproj\\. err\\. \\(px\\) +\\| +0\\.[0-9][0-9] \\|" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/demo_a/result.yml --json ${SB_OUT}/eval_rec_a.json)
sb_cli_test(eval_reconstruction_demo_coverage 0 "GT coverage \\(%\\) +\\| +(9[0-9]\\.[0-9]|100\\.0) \\|" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/demo_a/result.yml --json ${SB_OUT}/eval_rec_b.json)
# The truth scored as a model (tools/eval/gt_curve_result.py): no 3D error,
# the whole mask covered, the simulator's own sequence.
sb_cli_test(gt_curve_result_sim 0 "4 frames with the true centre line, 0 without"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/gt_curve_result.py ${SB_OUT}/sim_a ${SB_OUT}/truth_sim_a.yml)
set_tests_properties(cli:gt_curve_result_sim PROPERTIES FIXTURES_REQUIRED sim_a FIXTURES_SETUP truth_a)
sb_cli_test(eval_reconstruction_truth 0 "3D error mean \\(mm\\) +\\| +0\\.000 \\| +0\\.000 \\| +0\\.000 \\| +0\\.000 \\| +0\\.000"
            ${SB_BIN} eval reconstruction ${SB_OUT}/sim_a --result ${SB_OUT}/truth_sim_a.yml --json ${SB_OUT}/eval_truth.json)
set_tests_properties(cli:eval_reconstruction_truth PROPERTIES FIXTURES_REQUIRED "sim_a;truth_a")
# The split into frames whose truth stays in sight and the rest
# (tools/eval/visible_frames.py): the truth against itself, and two evals of
# different sequences refused.
# On sim_a, frames 0 and 2 are the ones whose truth runs hidden (behind the
# pad's edge) further than 15 px from the visible masks; the truth covers
# its own masks whole in both groups.
sb_cli_expect(visible_frames_truth RC 0
  MATCH "in sight +\\| +2 \\| +2 \\| .* \\| +100\\.0$" "hidden +\\| +2 \\| +2 \\| .* \\| +100\\.0$" "^hidden: sim_a f0, sim_a f2$"
  COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/visible_frames.py ${SB_OUT}/eval_truth.json ${SB_OUT}/eval_truth.json)
# Hand-written evals (tests/data/eval/visible_*.json) whose pooled figures
# are worked out by hand: in sight are frames 0 (truth max 3 px) and 1
# (15 px, the bound itself); 2 (15.01 px) and the rejected 3 are hidden.
# In sight: mean (0.5 x 100 + 1.0 x 300) / 400 = 0.875 px, max 9, coverage
# (190 + 100) / 300 = 96.7 %; hidden: frame 2 alone is scored.
sb_cli_expect(visible_frames_hand_figures RC 0
  MATCH "^in sight   \\|      2 \\|      2 \\|   0\\.875 \\|   9\\.00 \\|       96\\.7$"
        "^hidden     \\|      2 \\|      1 \\|   4\\.000 \\|  20\\.00 \\|       50\\.0$"
        "^hidden: fixture f2, fixture f3$"
  COMMAND python3 ${PROJECT_SOURCE_DIR}/tools/eval/visible_frames.py ${SB_DATA}/eval/visible_truth.json ${SB_DATA}/eval/visible_model.json)
set_tests_properties(cli:visible_frames_truth PROPERTIES FIXTURES_REQUIRED eval_truth)
set_tests_properties(cli:eval_reconstruction_truth PROPERTIES FIXTURES_SETUP eval_truth)
sb_cli_test(visible_frames_other_frames 2 "the two files do not score the same frames"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/visible_frames.py ${SB_OUT}/eval_truth.json ${SB_OUT}/eval_rec_a.json)
set_tests_properties(cli:visible_frames_other_frames PROPERTIES FIXTURES_REQUIRED "eval_truth;eval_rec_a")
sb_cli_test(gt_curve_result_cut 0 "4 frames with the true centre line, 0 without"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/gt_curve_result.py ${SB_OUT}/sim_a ${SB_OUT}/truth_cut_a.yml --max-px 15)
set_tests_properties(cli:gt_curve_result_cut PROPERTIES FIXTURES_REQUIRED sim_a)
sb_cli_test(gt_curve_result_bad_max 2 "--max-px needs a number, got 'far'"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/gt_curve_result.py ${SB_OUT}/sim_a ${SB_OUT}/truth_bad.yml --max-px far)
set_tests_properties(cli:gt_curve_result_bad_max PROPERTIES FIXTURES_REQUIRED sim_a)
# A curve cut where it leaves the detection maps (tools/eval/cut_hidden_result.py):
# the truth of sim_a against the fixture detector's maps of the same frames.
# The fixture detector's maps of sim_a lose the thread of frames 0 and 1
# (its models there keep no piece near them) and part of it in 2 and 3.
sb_cli_test(cut_hidden_result_det 0 "cut_hidden_result: .*cut_det_net\\.yml: 4 models: 0 whole, 2 cut, 2 with no piece left within 15 px; 2 written$"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/cut_hidden_result.py ${SB_OUT}/det_net ${SB_OUT}/truth_sim_a.yml ${SB_OUT}/cut_det_net.yml)
set_tests_properties(cli:cut_hidden_result_det PROPERTIES FIXTURES_REQUIRED "det_net;truth_a" FIXTURES_SETUP cut_a)
sb_cli_test(eval_reconstruction_cut 0 "Rejected \\(frames\\) +\\| +1/1 \\| +1/1 \\| +0/1 \\| +0/1 \\| +2/4$"
            ${SB_BIN} eval reconstruction ${SB_OUT}/det_net --result ${SB_OUT}/cut_det_net.yml --json ${SB_OUT}/eval_cut.json --allow-missing)
set_tests_properties(cli:eval_reconstruction_cut PROPERTIES FIXTURES_REQUIRED "det_net;cut_a")
sb_cli_test(cut_hidden_result_needs_maps 2 "has no det_left"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/cut_hidden_result.py ${SB_OUT}/sim_a ${SB_OUT}/truth_sim_a.yml ${SB_OUT}/cut_bad.yml)
set_tests_properties(cli:cut_hidden_result_needs_maps PROPERTIES FIXTURES_REQUIRED "sim_a;truth_a")
sb_cli_test(gt_curve_result_no_sequence 2 "cannot open .*does_not_exist/sequence\\.yml"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/gt_curve_result.py ${SB_DATA}/sequences/does_not_exist ${SB_OUT}/truth_bad.yml)
sb_cli_test(eval_reconstruction_demo_overlays 0 "overlays: 8 images in" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/demo_a/result.yml --json ${SB_OUT}/eval_rec_c.json --overlays ${SB_OUT}/eval_rec_overlays)
sb_cli_test(eval_reconstruction_pairs 0 "8 frames of 2 sequences \\(8 scored, 0 rejected\\)" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/demo_a/result.yml ${SB_OUT}/demo_b/sequence --result ${SB_OUT}/demo_b/result.yml --json ${SB_OUT}/eval_rec_pairs.json)
set_tests_properties(cli:eval_reconstruction_needs_result cli:eval_reconstruction_needs_json cli:eval_reconstruction_bad_result
  cli:eval_reconstruction_frame_count cli:eval_reconstruction_frame_index cli:eval_reconstruction_allow_missing
  cli:eval_reconstruction_demo_overlays PROPERTIES FIXTURES_REQUIRED demo_a)
set_tests_properties(cli:eval_reconstruction_demo_reprojection PROPERTIES FIXTURES_REQUIRED demo_a FIXTURES_SETUP eval_rec_a)
set_tests_properties(cli:eval_reconstruction_demo_coverage PROPERTIES FIXTURES_REQUIRED demo_a FIXTURES_SETUP eval_rec_b)
set_tests_properties(cli:eval_reconstruction_pairs PROPERTIES FIXTURES_REQUIRED "demo_a;demo_b")
add_test(NAME cli:eval_reconstruction_deterministic_json
         COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/eval_rec_a.json ${SB_OUT}/eval_rec_b.json)
set_tests_properties(cli:eval_reconstruction_deterministic_json PROPERTIES FIXTURES_REQUIRED "eval_rec_a;eval_rec_b")
sb_cli_test(eval_reconstruction_json_groups 0 "\"overall\": \\{" cat ${SB_OUT}/eval_rec_a.json)
set_tests_properties(cli:eval_reconstruction_json_groups PROPERTIES FIXTURES_REQUIRED eval_rec_a)

# reconstruct (issue 5): modules 2 and 3 over a recorded sequence. Bad usage
# and bad start-up files are refused naming what is wrong; on the demo's
# sequence (tier 1, with recorded det maps) and on a synthetic 640x480
# endoscope recording with a 6 mm baseline ("other people's data", made at
# test time by tests/data/endoscope/make-endoscope-sequence.py) every frame
# is reconstructed, and eval reconstruction finds a mean reprojection error
# below 1 px, a ground-truth coverage above 90% and no rejected frame; the
# same sequence gives the same result.yml bit for bit. The default config
# paths are relative to the repository root, so the tests pass them.
set(SB_TRACER ${PROJECT_SOURCE_DIR}/firmware_like/config/tracer.yml)
set(SB_REC_CONFIG --config ${SB_RIG} --tracer ${SB_TRACER})
sb_cli_test(reconstruct_needs_out 2 "usage: suturebox reconstruct SEQ --out RESULT\\.yml" ${SB_BIN} reconstruct ${SB_DEMO_SEQ} --detections recorded ${SB_REC_CONFIG})
sb_cli_test(reconstruct_bad_detections 2 "--detections must be recorded, network or threshold" ${SB_BIN} reconstruct ${SB_DEMO_SEQ} --out ${SB_OUT}/rec_bad.yml --detections magic ${SB_REC_CONFIG})
sb_cli_test(reconstruct_recorded_needs_det_maps 2 "sim_tracking-noloop/sequence\\.yml: frames\\[0\\] \\(index 0\\) has no det_left/det_right" ${SB_BIN} reconstruct ${SB_OUT}/sim_tracking-noloop --out ${SB_OUT}/rec_bad.yml --detections recorded ${SB_REC_CONFIG})
set_tests_properties(cli:reconstruct_recorded_needs_det_maps PROPERTIES FIXTURES_REQUIRED sim_tracking-noloop)
sb_cli_test(reconstruct_missing_tracer 2 "no-such-tracer\\.yml" ${SB_BIN} reconstruct ${SB_DEMO_SEQ} --out ${SB_OUT}/rec_bad.yml --config ${SB_RIG} --tracer ${SB_DATA}/config/no-such-tracer.yml)
sb_cli_test(reconstruct_bad_disparity_band 2 "rig_bad_disparity_band\\.yml: stereo\\.disparity_band: 0 is outside" ${SB_BIN} reconstruct ${SB_DATA}/sequences/lab_raw_64x48 --out ${SB_OUT}/rec_bad_band.yml --config ${SB_DATA}/config/rig_bad_disparity_band.yml --tracer ${PROJECT_SOURCE_DIR}/firmware_like/config/tracer.yml)
sb_cli_test(reconstruct_bad_knot_turn_weight 2 "rig_bad_knot_turn_weight\\.yml: nurbs\\.knot_turn_weight: -1 is outside" ${SB_BIN} reconstruct ${SB_DATA}/sequences/lab_raw_64x48 --out ${SB_OUT}/rec_bad_knots.yml --config ${SB_DATA}/config/rig_bad_knot_turn_weight.yml --tracer ${PROJECT_SOURCE_DIR}/firmware_like/config/tracer.yml)
sb_cli_test(reconstruct_bad_tracer_value 2 "tracer_bad_beam\\.yml: local\\.beam_width: 0 is outside" ${SB_BIN} reconstruct ${SB_DEMO_SEQ} --out ${SB_OUT}/rec_bad.yml --config ${SB_RIG} --tracer ${SB_DATA}/config/tracer_bad_beam.yml)
set_tests_properties(cli:reconstruct_needs_out cli:reconstruct_bad_detections cli:reconstruct_missing_tracer
  cli:reconstruct_bad_tracer_value PROPERTIES FIXTURES_REQUIRED demo_a)

# The demo's sequence carries det maps, so recorded detections apply.
sb_cli_test(reconstruct_demo_has_det_maps 0 "recorded detections: 4 frames" ${SB_BIN} check-seq ${SB_DEMO_SEQ})
sb_cli_test(reconstruct_demo_a 0 "reconstruct: 4 of 4 frames reconstructed" ${SB_BIN} reconstruct ${SB_DEMO_SEQ} --out ${SB_OUT}/rec_demo_a.yml --detections recorded ${SB_REC_CONFIG})
sb_cli_test(reconstruct_demo_b 0 "reconstruct: 4 of 4 frames reconstructed" ${SB_BIN} reconstruct ${SB_DEMO_SEQ} --out ${SB_OUT}/rec_demo_b.yml --detections recorded ${SB_REC_CONFIG})
set_tests_properties(cli:reconstruct_demo_has_det_maps PROPERTIES FIXTURES_REQUIRED demo_a)
set_tests_properties(cli:reconstruct_demo_a PROPERTIES FIXTURES_REQUIRED demo_a FIXTURES_SETUP rec_demo_a)
set_tests_properties(cli:reconstruct_demo_b PROPERTIES FIXTURES_REQUIRED demo_a FIXTURES_SETUP rec_demo_b)
add_test(NAME cli:reconstruct_demo_deterministic
         COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/rec_demo_a.yml ${SB_OUT}/rec_demo_b.yml)
set_tests_properties(cli:reconstruct_demo_deterministic PROPERTIES FIXTURES_REQUIRED "rec_demo_a;rec_demo_b")
sb_cli_test(reconstruct_demo_eval_reprojection 0 "Mean reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-9]+ *$" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/rec_demo_a.yml --json ${SB_OUT}/rec_demo_eval_a.json)
sb_cli_test(reconstruct_demo_eval_rejected 0 "Rejected \\(frames\\) .*\\| +0/4 *$" ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_OUT}/rec_demo_a.yml --json ${SB_OUT}/rec_demo_eval_b.json)
set_tests_properties(cli:reconstruct_demo_eval_reprojection cli:reconstruct_demo_eval_rejected PROPERTIES FIXTURES_REQUIRED "demo_a;rec_demo_a")

# The endoscope recording: generated twice (the generator is deterministic),
# reconstructed twice from its recorded masks (det maps on a white background).
set(SB_ENDO_MAKE ${SB_DATA}/endoscope/make-endoscope-sequence.py)
set(SB_ENDO_SEQ ${SB_OUT}/endoscope)
# Its promise (the script's docstring): three threads 60-90 mm long, 640x480, a 6 mm baseline.
sb_cli_test(endoscope_make_sequence 0 "endoscope: 3 frames 640x480, baseline 6 mm, thread lengths ([6-8][0-9]|90)\\.[0-9], ([6-8][0-9]|90)\\.[0-9], ([6-8][0-9]|90)\\.[0-9] mm$"
            python3 ${SB_ENDO_MAKE} ${SB_ENDO_SEQ})
add_test(NAME cli:endoscope_make_sequence_again COMMAND python3 ${SB_ENDO_MAKE} ${SB_OUT}/endoscope_again)
set_tests_properties(cli:endoscope_make_sequence PROPERTIES FIXTURES_SETUP endoscope)
set_tests_properties(cli:endoscope_make_sequence_again PROPERTIES FIXTURES_SETUP endoscope_again)
foreach(file sequence.yml calib.yml 000002_L.ppm 000002_det_R.pgm)
  add_test(NAME cli:endoscope_generator_deterministic_${file}
           COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_ENDO_SEQ}/${file} ${SB_OUT}/endoscope_again/${file})
  set_tests_properties(cli:endoscope_generator_deterministic_${file} PROPERTIES FIXTURES_REQUIRED "endoscope;endoscope_again")
endforeach()
# The generator's curves and masks agree: its true centre line, scored as
# a model against its own masks, lies on them (a point on the centre line
# of a line 3-5 px wide is within 1 px of one of its pixels) and covers
# nearly all of them (the 2 px coverage radius misses some of the widest
# ends), with no 3D error.
sb_cli_test(endoscope_truth_result 0 "3 frames with the true centre line, 0 without"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/gt_curve_result.py ${SB_ENDO_SEQ} ${SB_OUT}/truth_endo.yml)
set_tests_properties(cli:endoscope_truth_result PROPERTIES FIXTURES_REQUIRED endoscope FIXTURES_SETUP truth_endo)
sb_cli_expect(endoscope_truth_lies_on_its_masks RC 0
  MATCH "Mean reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-4][0-9] *$" "Max reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-9]+ *$"
        "GT coverage \\(%\\) .*\\| +(9[5-9]\\.[0-9]|100\\.0) *$" "3D error max \\(mm\\) .*\\| +0\\.000 *$"
  COMMAND ${SB_BIN} eval reconstruction ${SB_ENDO_SEQ} --result ${SB_OUT}/truth_endo.yml --json ${SB_OUT}/truth_endo_eval.json)
set_tests_properties(cli:endoscope_truth_lies_on_its_masks PROPERTIES FIXTURES_REQUIRED "endoscope;truth_endo")
# cut_hidden_result on models moved by hand (tests/cli/make-cut-fixture.py):
# frame 0 the truth (whole), frame 1 its second half out of the images (cut
# to the first half, within 15 px of the masks), frame 2 all of it (nothing
# left, so eval rejects it).
sb_cli_test(cut_fixture_make 0 "cut_fixture\\.yml: 3 models"
            /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/make-cut-fixture.py ${SB_ENDO_SEQ} ${SB_OUT}/cut_fixture.yml)
set_tests_properties(cli:cut_fixture_make PROPERTIES FIXTURES_REQUIRED endoscope FIXTURES_SETUP cut_fixture)
sb_cli_test(cut_hidden_result_hand_models 0 "cut_fixture_cut\\.yml: 3 models: 1 whole, 1 cut, 1 with no piece left within 15 px; 2 written$"
            /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tools/eval/cut_hidden_result.py ${SB_ENDO_SEQ} ${SB_OUT}/cut_fixture.yml ${SB_OUT}/cut_fixture_cut.yml)
set_tests_properties(cli:cut_hidden_result_hand_models PROPERTIES FIXTURES_REQUIRED "endoscope;cut_fixture" FIXTURES_SETUP cut_fixture_cut)
sb_cli_expect(eval_reconstruction_hand_cut_models RC 0
  MATCH "frame +0  tier 1  reproj mean 0\\.[0-9]+ max 0\\.[0-9]+ px  coverage (9[5-9]|100)\\.[0-9]%"
        "frame +1  tier 1  reproj mean [0-9]\\.[0-9]+ max (1[0-5]|[0-9])\\.[0-9]+ px  coverage (4[5-9]|5[0-5])\\.[0-9]%"
        "frame +2  tier 1  rejected \\(ok: 0\\)" "Rejected \\(frames\\) +\\| +1/3 "
  COMMAND ${SB_BIN} eval reconstruction ${SB_ENDO_SEQ} --result ${SB_OUT}/cut_fixture_cut.yml --json ${SB_OUT}/cut_fixture_eval.json --allow-missing)
set_tests_properties(cli:eval_reconstruction_hand_cut_models PROPERTIES FIXTURES_REQUIRED "endoscope;cut_fixture_cut")
sb_cli_test(endoscope_is_a_valid_sequence 0 "images: 640 x 480 RGB \\(P6\\), rectified" ${SB_BIN} check-seq ${SB_ENDO_SEQ})
sb_cli_test(reconstruct_endoscope_a 0 "reconstruct: 3 of 3 frames reconstructed" ${SB_BIN} reconstruct ${SB_ENDO_SEQ} --out ${SB_OUT}/rec_endo_a.yml --detections recorded ${SB_REC_CONFIG})
sb_cli_test(reconstruct_endoscope_b 0 "reconstruct: 3 of 3 frames reconstructed" ${SB_BIN} reconstruct ${SB_ENDO_SEQ} --out ${SB_OUT}/rec_endo_b.yml --detections recorded ${SB_REC_CONFIG})
set_tests_properties(cli:endoscope_is_a_valid_sequence PROPERTIES FIXTURES_REQUIRED endoscope)
set_tests_properties(cli:reconstruct_endoscope_a PROPERTIES FIXTURES_REQUIRED endoscope FIXTURES_SETUP rec_endo_a)
set_tests_properties(cli:reconstruct_endoscope_b PROPERTIES FIXTURES_REQUIRED endoscope FIXTURES_SETUP rec_endo_b)
add_test(NAME cli:reconstruct_endoscope_deterministic
         COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/rec_endo_a.yml ${SB_OUT}/rec_endo_b.yml)
set_tests_properties(cli:reconstruct_endoscope_deterministic PROPERTIES FIXTURES_REQUIRED "rec_endo_a;rec_endo_b")
sb_cli_test(reconstruct_endoscope_eval_reprojection 0 "Mean reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-9]+ *$" ${SB_BIN} eval reconstruction ${SB_ENDO_SEQ} --result ${SB_OUT}/rec_endo_a.yml --json ${SB_OUT}/rec_endo_eval_a.json)
sb_cli_test(reconstruct_endoscope_eval_coverage 0 "GT coverage \\(%\\) .*\\| +(90\\.[1-9]|9[1-9]\\.[0-9]|100\\.0) *$" ${SB_BIN} eval reconstruction ${SB_ENDO_SEQ} --result ${SB_OUT}/rec_endo_a.yml --json ${SB_OUT}/rec_endo_eval_b.json)
sb_cli_test(reconstruct_endoscope_eval_rejected 0 "Rejected \\(frames\\) .*\\| +0/3 *$" ${SB_BIN} eval reconstruction ${SB_ENDO_SEQ} --result ${SB_OUT}/rec_endo_a.yml --json ${SB_OUT}/rec_endo_eval_c.json)
sb_cli_test(reconstruct_endoscope_eval_3d_error 0 "3D error mean \\(mm\\) .*\\| +0\\.[0-9]+ *$" ${SB_BIN} eval reconstruction ${SB_ENDO_SEQ} --result ${SB_OUT}/rec_endo_a.yml --json ${SB_OUT}/rec_endo_eval_d.json)
set_tests_properties(cli:reconstruct_endoscope_eval_reprojection cli:reconstruct_endoscope_eval_coverage
  cli:reconstruct_endoscope_eval_rejected cli:reconstruct_endoscope_eval_3d_error PROPERTIES FIXTURES_REQUIRED "endoscope;rec_endo_a")

# eval tracking (module 4's evaluation): eval reconstruction's figures, plus
# the tracker's states from the result frames' `tracking` keys. Bad usage is
# refused; a reconstruct result (no states) is scored and says no states were
# recorded; a hand-written result with states (tests/data/eval) gives the
# counts and the reinit/lost events, in the table and in the JSON; a
# non-string state is refused naming file and key; the figures and JSON are
# eval reconstruction's exactly, whose JSON has no tracking object.
sb_cli_test(eval_tracking_has_own_help 0 "usage: suturebox eval tracking SEQ --result RESULT\\.yml" ${SB_BIN} eval tracking --help)
sb_cli_test(eval_tracking_listed_by_eval 0 "suturebox eval tracking SEQ --result" ${SB_BIN} eval --help)
sb_cli_test(eval_tracking_needs_result 2 "suturebox eval tracking: SEQ '.*sequence' needs its --result RESULT\\.yml after it" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --json ${SB_OUT}/eval_trk_bad.json)
sb_cli_test(eval_tracking_needs_json 2 "usage: suturebox eval tracking" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_EVAL_DATA}/result_tracking_4_frames.yml)
sb_cli_test(eval_tracking_bad_state_type 2 "result_tracking_bad_type\\.yml: frames\\[1\\]\\.tracking: must be a string, found an int" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_EVAL_DATA}/result_tracking_bad_type.yml --json ${SB_OUT}/eval_trk_bad.json)
sb_cli_test(eval_tracking_no_states 0 "tracking: no tracking states were recorded" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_OUT}/rec_demo_a.yml --json ${SB_OUT}/eval_trk_none.json)
sb_cli_test(eval_tracking_no_states_figures 0 "3D tracking: 4 frames of 1 sequence \\(4 scored, 0 rejected\\)" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_OUT}/rec_demo_a.yml --json ${SB_OUT}/eval_trk_none_b.json)
sb_cli_test(eval_tracking_no_states_json 0 "^    \"frames_without_state\": 4,$" cat ${SB_OUT}/eval_trk_none.json)
set_tests_properties(cli:eval_tracking_needs_result cli:eval_tracking_needs_json cli:eval_tracking_bad_state_type
  PROPERTIES FIXTURES_REQUIRED demo_a)
set_tests_properties(cli:eval_tracking_no_states PROPERTIES FIXTURES_REQUIRED "demo_a;rec_demo_a" FIXTURES_SETUP eval_trk_none)
set_tests_properties(cli:eval_tracking_no_states_figures PROPERTIES FIXTURES_REQUIRED "demo_a;rec_demo_a")
set_tests_properties(cli:eval_tracking_no_states_json PROPERTIES FIXTURES_REQUIRED eval_trk_none)
set(SB_TRK_RESULT ${SB_EVAL_DATA}/result_tracking_4_frames.yml)
sb_cli_test(eval_tracking_states 0 "tracking states: init 1, tracked 1, reinit 1, lost 1. frames without a state: 0. reinit/lost events: 2" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_TRK_RESULT} --json ${SB_OUT}/eval_trk_states.json)
sb_cli_test(eval_tracking_lost_event 0 "^  lost    sequence frame      2  mask support 0\\.42 < 0\\.70$" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_TRK_RESULT} --json ${SB_OUT}/eval_trk_events.json)
sb_cli_test(eval_tracking_reinit_event 0 "^  reinit  sequence frame      3  1 frame lost. re-initialised from a full detection$" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_TRK_RESULT} --json ${SB_OUT}/eval_trk_events_b.json)
sb_cli_test(eval_tracking_figures 0 "Rejected \\(frames\\) +\\| +1/4 " ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_TRK_RESULT} --json ${SB_OUT}/eval_trk_figures.json)
sb_cli_test(eval_reconstruction_ignores_states 0 "Rejected \\(frames\\) +\\| +1/4 " ${SB_BIN} eval reconstruction ${SB_DEMO_SEQ} --result ${SB_TRK_RESULT} --json ${SB_OUT}/eval_rec_states.json)
set_tests_properties(cli:eval_tracking_states cli:eval_tracking_lost_event cli:eval_tracking_reinit_event cli:eval_tracking_figures
  cli:eval_reconstruction_ignores_states PROPERTIES FIXTURES_REQUIRED demo_a)
set_tests_properties(cli:eval_tracking_states PROPERTIES FIXTURES_SETUP eval_trk_states)
set_tests_properties(cli:eval_reconstruction_ignores_states PROPERTIES FIXTURES_SETUP eval_rec_states)
sb_cli_test(eval_tracking_json_states 0 "\"states\": \\{\"init\": 1, \"tracked\": 1, \"reinit\": 1, \"lost\": 1\\}" cat ${SB_OUT}/eval_trk_states.json)
sb_cli_test(eval_tracking_json_event 0 "\\{\"pair\": 0, \"sequence\": \".*demo_a/sequence\", \"index\": 2, \"state\": \"lost\", \"reason\": \"mask support 0\\.42 < 0\\.70\"\\}" cat ${SB_OUT}/eval_trk_states.json)
set_tests_properties(cli:eval_tracking_json_states cli:eval_tracking_json_event PROPERTIES FIXTURES_REQUIRED eval_trk_states)
add_test(NAME cli:eval_tracking_json_is_reconstruction_json_plus_tracking
         COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/same-figures.py ${SB_OUT}/eval_rec_states.json ${SB_OUT}/eval_trk_states.json)
set_tests_properties(cli:eval_tracking_json_is_reconstruction_json_plus_tracking PROPERTIES FIXTURES_REQUIRED "eval_trk_states;eval_rec_states")

# track (issue 6): module 4 over a recorded sequence. Bad usage and bad
# start-up files are refused naming what is wrong; the demo's sequence (one
# thread moving) is tracked from its recorded maps (one init, then tracked
# frames) and the 640x480 endoscope recording (a different thread in every
# frame) is reinitialised at every frame after the first (the loss checks,
# with pixel thresholds scaled to the image, see that the model is not the
# frame's thread), both with a mean reprojection error below 1 px and the
# same sequence giving the same result.yml bit for bit; the simulated
# one-loop recording is tracked with the committed U-Net in the loop (the
# full frame to initialise, then tiles along the model).
set(SB_TRACKING ${PROJECT_SOURCE_DIR}/firmware_like/config/tracking.yml)
set(SB_TRK_CONFIG --config ${SB_RIG} --tracer ${SB_TRACER} --tracking ${SB_TRACKING})
sb_cli_test(track_needs_out 2 "usage: suturebox track SEQ --out RESULT\\.yml" ${SB_BIN} track ${SB_DEMO_SEQ} ${SB_TRK_CONFIG})
sb_cli_test(track_bad_mode 2 "--mode must be full, mask, trace or none" ${SB_BIN} track ${SB_DEMO_SEQ} --out ${SB_OUT}/trk_bad.yml --mode kalman ${SB_TRK_CONFIG})
sb_cli_test(track_bad_detections 2 "--detections must be recorded, network or threshold" ${SB_BIN} track ${SB_DEMO_SEQ} --out ${SB_OUT}/trk_bad.yml --detections magic ${SB_TRK_CONFIG})
sb_cli_test(track_missing_tracking_file 2 "no-such-tracking\\.yml" ${SB_BIN} track ${SB_DEMO_SEQ} --out ${SB_OUT}/trk_bad.yml --config ${SB_RIG} --tracer ${SB_TRACER} --tracking ${SB_DATA}/config/no-such-tracking.yml)
sb_cli_test(track_bad_tracking_value 2 "tracking_bad_support\\.yml: loss\\.min_mask_support: 1\\.5 is outside" ${SB_BIN} track ${SB_DEMO_SEQ} --out ${SB_OUT}/trk_bad.yml --config ${SB_RIG} --tracer ${SB_TRACER} --tracking ${SB_DATA}/config/tracking_bad_support.yml)
sb_cli_test(track_recorded_needs_det_maps 2 "frames\\[0\\] \\(index 0\\) has no det_left/det_right" ${SB_BIN} track ${SB_OUT}/sim_tracking-noloop --out ${SB_OUT}/trk_bad.yml --detections recorded ${SB_TRK_CONFIG})
set_tests_properties(cli:track_needs_out cli:track_bad_mode cli:track_bad_detections cli:track_missing_tracking_file
  cli:track_bad_tracking_value PROPERTIES FIXTURES_REQUIRED demo_a)
set_tests_properties(cli:track_recorded_needs_det_maps PROPERTIES FIXTURES_REQUIRED sim_tracking-noloop)
foreach(run a b)
  sb_cli_test(track_demo_${run} 0 "track: 4 of 4 frames with a model" ${SB_BIN} track ${SB_DEMO_SEQ} --out ${SB_OUT}/trk_demo_${run}.yml --detections recorded ${SB_TRK_CONFIG})
  set_tests_properties(cli:track_demo_${run} PROPERTIES FIXTURES_REQUIRED demo_a FIXTURES_SETUP trk_demo_${run})
  sb_cli_test(track_endoscope_${run} 0 "track: 3 of 3 frames with a model" ${SB_BIN} track ${SB_ENDO_SEQ} --out ${SB_OUT}/trk_endo_${run}.yml --detections recorded ${SB_TRK_CONFIG})
  set_tests_properties(cli:track_endoscope_${run} PROPERTIES FIXTURES_REQUIRED endoscope FIXTURES_SETUP trk_endo_${run})
endforeach()
foreach(what demo endo)
  add_test(NAME cli:track_${what}_deterministic
           COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/trk_${what}_a.yml ${SB_OUT}/trk_${what}_b.yml)
  set_tests_properties(cli:track_${what}_deterministic PROPERTIES FIXTURES_REQUIRED "trk_${what}_a;trk_${what}_b")
endforeach()
sb_cli_test(track_demo_states 0 "tracking states: init 1, tracked 3, reinit 0, lost 0" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_OUT}/trk_demo_a.yml --json ${SB_OUT}/trk_demo_eval_a.json)
sb_cli_test(track_demo_reprojection 0 "Mean reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-9]+ *$" ${SB_BIN} eval tracking ${SB_DEMO_SEQ} --result ${SB_OUT}/trk_demo_a.yml --json ${SB_OUT}/trk_demo_eval_b.json)
set_tests_properties(cli:track_demo_states cli:track_demo_reprojection PROPERTIES FIXTURES_REQUIRED "demo_a;trk_demo_a")
sb_cli_test(track_endoscope_states 0 "tracking states: init 1, tracked 0, reinit 2, lost 0" ${SB_BIN} eval tracking ${SB_ENDO_SEQ} --result ${SB_OUT}/trk_endo_a.yml --json ${SB_OUT}/trk_endo_eval_a.json)
sb_cli_test(track_endoscope_reprojection 0 "Mean reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-9]+ *$" ${SB_BIN} eval tracking ${SB_ENDO_SEQ} --result ${SB_OUT}/trk_endo_a.yml --json ${SB_OUT}/trk_endo_eval_b.json)
sb_cli_test(track_endoscope_coverage 0 "GT coverage \\(%\\) .*\\| +(90\\.[1-9]|9[1-9]\\.[0-9]|100\\.0) *$" ${SB_BIN} eval tracking ${SB_ENDO_SEQ} --result ${SB_OUT}/trk_endo_a.yml --json ${SB_OUT}/trk_endo_eval_c.json)
set_tests_properties(cli:track_endoscope_states cli:track_endoscope_reprojection cli:track_endoscope_coverage
  PROPERTIES FIXTURES_REQUIRED "endoscope;trk_endo_a")
sb_cli_test(track_network_oneloop 0 "track: 3 of 3 frames with a model" ${SB_BIN} track ${SB_OUT}/sim_tracking-oneloop --out ${SB_OUT}/trk_net.yml --detections network ${SB_TRK_CONFIG} --detector ${PROJECT_SOURCE_DIR}/firmware_like/config/detector.yml)
set_tests_properties(cli:track_network_oneloop PROPERTIES FIXTURES_REQUIRED sim_tracking-oneloop FIXTURES_SETUP trk_net)
sb_cli_test(track_network_oneloop_states 0 "tracking states: init 1, tracked 2, reinit 0, lost 0" ${SB_BIN} eval tracking ${SB_OUT}/sim_tracking-oneloop --result ${SB_OUT}/trk_net.yml --json ${SB_OUT}/trk_net_eval_a.json)
sb_cli_test(track_network_oneloop_reprojection 0 "Mean reproj\\. err\\. \\(px\\) .*\\| +0\\.[0-9]+ *$" ${SB_BIN} eval tracking ${SB_OUT}/sim_tracking-oneloop --result ${SB_OUT}/trk_net.yml --json ${SB_OUT}/trk_net_eval_b.json)
set_tests_properties(cli:track_network_oneloop_states cli:track_network_oneloop_reprojection PROPERTIES FIXTURES_REQUIRED "sim_tracking-oneloop;trk_net")

# jitter (issue 7): the loop's wake-up latency as JSON. A short run without
# cyclictest (CI machines may not grant its priority) reports our samples;
# bad values are refused.
sb_cli_test(jitter_short 0 "\"ours\": \\{\"samples\": [1-9][0-9]+, \"p50_us\": [0-9]+" ${SB_BIN} jitter --seconds 0.3 --no-cyclictest)
sb_cli_test(jitter_bad_interval 2 "--interval-us in \\[100, 10000\\]" ${SB_BIN} jitter --interval-us 5)

# run (issue 22): the tail-shortening trial, the loop in lockstep against
# the simulated rig with the U-Net, the tracker and the state machine. Seed
# 4 succeeds (the true tail 52.5 mm at the start, 31.4 at the end); two runs
# give the same report bit for bit; the injected faults end in their
# documented states, the tail never pulled below 2 cm.
set(SB_RUN_CONFIG --config ${SB_RIG} --tracer ${SB_TRACER} --tracking ${SB_TRACKING} --detector ${SB_DETECTOR})
# The loop's ticks touch no heap (OpenCV's forwards are served by the
# allocation pool); a sanitizer build has no pool, so there only the line
# itself is checked.
if(SUTUREBOX_SANITIZE)
  set(SB_CYCLE_HEAP "heap allocations in the loop's cycles: [0-9]+")
else()
  set(SB_CYCLE_HEAP "heap allocations in the loop's cycles: 0$")
endif()
sb_cli_test(run_bad_seconds 2 "--seconds must be a whole number in \\[1, 3600\\]" ${SB_BIN} run --seconds 0 ${SB_RUN_CONFIG})
sb_cli_test(run_bad_period 2 "--period-ms must be a whole number in \\[10, 1000\\]" ${SB_BIN} run --period-ms 5 ${SB_RUN_CONFIG})
sb_cli_test(run_bad_fault 2 "--fault must be heartbeat, camera-drop" ${SB_BIN} run --fault meteor ${SB_RUN_CONFIG})
sb_cli_test(run_log_with_trials 2 "--log writes one trial's run log" ${SB_BIN} run --start --trials 2 --log x.csv ${SB_RUN_CONFIG})
sb_cli_test(run_missing_detector_file 2 "no-such-detector\\.yml" ${SB_BIN} run --config ${SB_RIG} --tracer ${SB_TRACER} --tracking ${SB_TRACKING} --detector ${SB_DATA}/config/no-such-detector.yml)
add_test(NAME cli:run_out_dir COMMAND ${CMAKE_COMMAND} -E make_directory ${SB_OUT})
set_tests_properties(cli:run_out_dir PROPERTIES FIXTURES_SETUP run_out_dir)
foreach(r a b)
  sb_cli_expect(run_trial_${r} RC 0
                MATCH "^trial seed 4: SUCCESS\\. final state done; true tail [0-9]+\\.[0-9] mm at the end \\(52\\.5 at the start, lowest [0-9]+\\.[0-9]\\)"
                      "confirm -> done: the tail is confirmed"
                      "safety: none; commands sent [0-9]+, refused 0"
                      "${SB_CYCLE_HEAP}"
                COMMAND ${SB_BIN} run --start --seed 4 --report ${SB_OUT}/trial_${r}.json ${SB_RUN_CONFIG})
  set_tests_properties(cli:run_trial_${r} PROPERTIES FIXTURES_SETUP run_${r} FIXTURES_REQUIRED run_out_dir)
endforeach()
add_test(NAME cli:run_trial_is_bit_identical
         COMMAND ${CMAKE_COMMAND} -E compare_files ${SB_OUT}/trial_a.json ${SB_OUT}/trial_b.json)
set_tests_properties(cli:run_trial_is_bit_identical PROPERTIES FIXTURES_REQUIRED "run_a;run_b")
# The arm's link goes silent 0.3 s into the pull: the supervisor latches
# the heartbeat fault, the machine aborts, the tail stays where it was.
sb_cli_expect(run_fault_heartbeat RC 1
              MATCH "cause: aborted: the safety supervisor latched a safe stop \\(arm heartbeat lost\\)"
                    "lowest [2-9][0-9]\\.[0-9]\\)"
                    "the stop's reaction: disable \\(holds streamed 0, hold requests 0, disable requests [1-9][0-9]*, heartbeats withheld [1-9][0-9]*\\). the arm ended DISABLED"
              COMMAND ${SB_BIN} run --start --seed 4 --fault heartbeat ${SB_RUN_CONFIG})
# A perception stall of a second: the supervisor's perception timeout.
sb_cli_expect(run_fault_perception_stall RC 1
              MATCH "cause: aborted: the safety supervisor latched a safe stop \\(perception timeout\\)"
                    "lowest [2-9][0-9]\\.[0-9]\\)"
                    "the stop's reaction: controller hold \\(holds streamed 500, hold requests 1, disable requests 0, heartbeats withheld 0\\). the arm ended PAUSED"
              COMMAND ${SB_BIN} run --start --seed 4 --fault perception-stall ${SB_RUN_CONFIG})
# Two trials on two worker processes: the progress lines, the table and the report.
sb_cli_expect(run_two_trials RC 0
              MATCH "^\\[  [12]/2 +[0-9]+ s\\] seed 4: success, true tail [0-9]+\\.[0-9] mm"
                    "^\\[  [12]/2 +[0-9]+ s\\] seed 5: success"
                    "^ +2 +2 +100\\.0% +[0-9.]+ cm +[0-9.]+ s +0 "
              COMMAND ${SB_BIN} run --start --trials 2 --seed 4 --jobs 2 --report ${SB_OUT}/two-trials.json ${SB_RUN_CONFIG})
set_tests_properties(cli:run_two_trials PROPERTIES FIXTURES_SETUP two_trials FIXTURES_REQUIRED run_out_dir)
add_test(NAME cli:run_two_trials_report
         COMMAND ${SB_EXPECT} 0 "\"trials\": 2," "\"successes\": 2," "\"success_rate\": 1\\.0000," "\"over_pulled\": 0,"
                 "\"failures\": \\[\\]," -- ${CMAKE_COMMAND} -E cat ${SB_OUT}/two-trials.json)
set_tests_properties(cli:run_two_trials_report PROPERTIES FIXTURES_REQUIRED two_trials)
# run --realtime: the same control box on threads against the wall-time
# rig, 4 s of wall time (the arm powers up, the task is still under way):
# behaviour, not timing: the arm commanded without a refusal, no heap in
# the cycles of any thread, the start-up calibration (the checkpoint window
# sized from the simulated arm's 100 ms watchdog: 49 ms) and the real-time
# figures printed; the run ends at its time limit, or in a safe stop that
# is handled (its reaction printed). Not a timing test: this shared 2-core
# machine still stops about one real-time trial in three (the simulated
# arm's messages late behind its world's thread, perception overrunning its
# period), which tools/realtime-soak.sh measures (docs/runtime.md). The
# lockstep-only options are refused.
if(SUTUREBOX_SANITIZE)
  # The sanitized build runs several times slower than the budgets assume
  # (a fast task 0.3-0.7 ms, a perception pass 1.6 s in the debug CI): the
  # loop's overrun limit latches the safe stop, as it must. What is checked
  # there: the run ends in a defined state, with its figures printed.
  sb_cli_expect(run_realtime_smoke RC 1
                MATCH "^trial seed 4: FAILURE\\. final state [a-z_]+;"
                      "safety: [a-z]"
                      "${SB_CYCLE_HEAP}"
                      "real time: the loop's threads ran [0-9]+\\.[0-9] s of wall time"
                      "fast group: [1-9][0-9]+ activations"
                COMMAND ${SB_BIN} run --realtime --start --seed 4 --seconds 4 ${SB_RUN_CONFIG})
else()
  sb_cli_expect(run_realtime_smoke RC 1
                MATCH "^trial seed 4: FAILURE\\. final state [a-z_]+;"
                      "cause: (not finished within the time limit|aborted: the safety supervisor latched a safe stop)"
                      "safety: [a-z :-]+. commands sent [1-9][0-9]*, refused 0"
                      "start-up calibration: the fast group woke up to [0-9.]+ ms late .*checkpoint window 49\\.000 ms \\(half the arm's watchdog of 100\\.000 ms, less a tick\\)"
                      "${SB_CYCLE_HEAP}"
                      "real time: the loop's threads ran [4-9]\\.[0-9] s of wall time"
                      "perception: [1-9][0-9]* activations"
                      "fast group: [1-9][0-9]+ activations"
                      "simulated world: [1-9][0-9]* frames exposed at 33\\.3 ms"
                COMMAND ${SB_BIN} run --realtime --start --seed 4 --seconds 4 ${SB_RUN_CONFIG})
endif()
set_tests_properties(cli:run_realtime_smoke PROPERTIES RUN_SERIAL TRUE)
sb_cli_test(run_realtime_not_with_log 2 "--realtime runs one trial on the simulated rig in real time; --log is lockstep only" ${SB_BIN} run --realtime --start --log x.csv ${SB_RUN_CONFIG})
sb_cli_test(run_realtime_not_with_trials 2 "--realtime .*--trials is lockstep only" ${SB_BIN} run --realtime --start --trials 2 ${SB_RUN_CONFIG})
sb_cli_test(run_realtime_not_with_fault 2 "--realtime .*--fault is lockstep only" ${SB_BIN} run --realtime --start --fault heartbeat ${SB_RUN_CONFIG})
# cmake --install: the installed binary runs from its share folder with the
# installed configs and model (3 simulated seconds: still lifting).
add_test(NAME cli:install_to_prefix COMMAND ${CMAKE_COMMAND} --install ${CMAKE_BINARY_DIR} --prefix ${SB_OUT}/install)
set_tests_properties(cli:install_to_prefix PROPERTIES FIXTURES_SETUP installed FIXTURES_REQUIRED run_out_dir)
add_test(NAME cli:installed_run_from_share
         COMMAND ${SB_EXPECT} 1 "^trial seed 4: FAILURE\\. final state lift" "cause: not finished within the time limit, in lift"
                 -- ${SB_OUT}/install/bin/suturebox run --start --seed 4 --seconds 3
         WORKING_DIRECTORY ${SB_OUT}/install/share/suturebox)
set_tests_properties(cli:installed_run_from_share PROPERTIES FIXTURES_REQUIRED installed)
# Everything the rig needs is in place under the prefix: the binary, the
# model, the example configs, the systemd unit (naming the installed binary
# and share folder), its user, its udev rule and its environment file; and
# systemd-analyze accepts the unit (skipped where systemd is not installed).
add_test(NAME cli:installed_files
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/installed-files.sh files ${SB_OUT}/install)
add_test(NAME cli:installed_unit_verifies
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/installed-files.sh verify ${SB_OUT}/install)
set_tests_properties(cli:installed_files cli:installed_unit_verifies PROPERTIES FIXTURES_REQUIRED installed)
set_tests_properties(cli:installed_unit_verifies PROPERTIES SKIP_RETURN_CODE 77)
# The model lost under the tool for a second: the machine holds, then goes on and succeeds.
sb_cli_expect(run_fault_occlusion RC 0
              MATCH "pull -> hold: no fresh model" "hold -> localize: the cause of the hold cleared" "^trial seed 4: SUCCESS"
              COMMAND ${SB_BIN} run --start --seed 4 --fault occlusion ${SB_RUN_CONFIG})

# The operator: the arm never moves before an explicit start.
# --trials runs on worker processes with nobody at a terminal: it needs
# --start. Without --start and with nothing on stdin, the trial ends
# without a start and without one command to the arm. A script on stdin
# (timed: the same run every time) starts, pauses, resumes, stops and
# resets the task; its transitions show in that order with their reasons,
# and the reset returns the machine to idle.
sb_cli_test(run_trials_need_start 2 "--trials runs on worker processes.*add --start" ${SB_BIN} run --trials 2 ${SB_RUN_CONFIG})
add_test(NAME cli:run_without_start_moves_nothing
         COMMAND ${SB_IN_ORDER} 1 "# nobody at the console\\n"
                 "the operator's start from stdin"
                 "waiting for operator start"
                 "^trial seed 4: FAILURE\\. final state idle"
                 "cause: the operator never started the task: the operator's input ended without a start"
                 "safety: none; commands sent 0, refused 0"
                 -- ${SB_BIN} run --seed 4 ${SB_RUN_CONFIG})
add_test(NAME cli:run_operator_script
         COMMAND ${SB_IN_ORDER} 1 "# a scripted operator\\n@0.5 start\\n@4 pause\\n@5 resume\\n@7 stop\\n@8 reset\\n"
                 "operator: waiting for 'start' on stdin"
                 "^ +0\\.00 s  waiting for operator start"
                 "^ +0\\.50 s  operator: start"
                 "^ +4\\.00 s  operator: pause"
                 "^ +5\\.00 s  operator: resume"
                 "^ +7\\.00 s  operator: stop"
                 "^ +8\\.00 s  operator: reset"
                 "^trial seed 4: FAILURE\\. final state idle"
                 "cause: ended in idle: the operator's reset, and no start after it"
                 "^  0\\.50 s idle -> wait_arm: the operator's start"
                 "^  4\\.00 s [a-z_]+ -> paused: the operator's pause"
                 "^  5\\.00 s paused -> [a-z_]+: the operator's resume"
                 "^  7\\.00 s [a-z_]+ -> aborted: the operator's stop"
                 "^  8\\.00 s aborted -> idle: the operator's reset"
                 -- ${SB_BIN} run --seed 4 --seconds 20 ${SB_RUN_CONFIG})
# After a safety stop: the operator's reset asks the supervisor's too, which
# refuses it while the arm is not heard from; a start is refused while the
# stop is latched, and the arm stays disabled.
add_test(NAME cli:run_reset_after_a_safety_stop
         COMMAND ${SB_IN_ORDER} 1 "start\\n@9 reset\\n@10 start\\n@11 quit\\n"
                 "^ +6\\.[0-9]+ s  aborted"
                 "^ +9\\.00 s  operator: reset"
                 "^ +9\\.00 s  operator: safety stop reset refused: the arm is not heard from"
                 "^ +10\\.00 s  operator: start refused: the safety stop is latched \\(arm heartbeat lost\\)"
                 "the stop's reaction: disable .*the arm ended DISABLED"
                 -- ${SB_BIN} run --seed 4 --fault heartbeat ${SB_RUN_CONFIG})

# --record DIR: the frames the perception task grabbed (2 simulated
# seconds at 10 Hz: 20), written between cycles as a recorded sequence that
# check-seq reads back, as many frames as were grabbed. A folder holding a
# file suturebox did not write is refused before the trial, and kept.
sb_cli_expect(run_record RC 1
              MATCH "^recorded 20 frames -> .*recorded-trial \\(the perception task grabbed 20 good frames\\)"
                    "${SB_CYCLE_HEAP}"
              COMMAND ${SB_BIN} run --start --seed 4 --seconds 2 --record ${SB_OUT}/recorded-trial ${SB_RUN_CONFIG})
set_tests_properties(cli:run_record PROPERTIES FIXTURES_SETUP recorded_trial FIXTURES_REQUIRED run_out_dir)
sb_cli_test(run_record_check_seq 0 "^frames: 20 over 1\\.900 s" ${SB_BIN} check-seq ${SB_OUT}/recorded-trial)
set_tests_properties(cli:run_record_check_seq PROPERTIES FIXTURES_REQUIRED recorded_trial)
add_test(NAME cli:run_record_foreign_folder_setup
         COMMAND sh -c "mkdir -p ${SB_OUT}/foreign-record && echo mine > ${SB_OUT}/foreign-record/lab-notes.txt")
set_tests_properties(cli:run_record_foreign_folder_setup PROPERTIES FIXTURES_SETUP foreign_record)
sb_cli_test(run_record_refuses_a_foreign_folder 2 "cause: --record: .*lab-notes\\.txt"
            ${SB_BIN} run --start --seed 4 --seconds 1 --record ${SB_OUT}/foreign-record ${SB_RUN_CONFIG})
sb_cli_test(run_record_keeps_the_foreign_file 0 "^mine$" ${CMAKE_COMMAND} -E cat ${SB_OUT}/foreign-record/lab-notes.txt)
set_tests_properties(cli:run_record_refuses_a_foreign_folder PROPERTIES FIXTURES_SETUP foreign_record_refused
                     FIXTURES_REQUIRED foreign_record)
set_tests_properties(cli:run_record_keeps_the_foreign_file PROPERTIES FIXTURES_REQUIRED "foreign_record;foreign_record_refused")
sb_cli_test(run_record_with_trials 2 "--record records one trial" ${SB_BIN} run --start --trials 2 --record x ${SB_RUN_CONFIG})

# --replay SEQ: perception and the machine over a recording, the arm a dry
# run. The trial recorded above replays to its end; the dry-run arm was
# given commands (logged, one row each, and in the run log's command
# columns) and sent nothing to any arm. A simulated recording replays under
# a scripted operator as the simulated rig does. A missing recording and a
# truncated frame are refused at start-up, naming the file, exit 2.
add_test(NAME cli:run_replay_logs_removed
         COMMAND ${CMAKE_COMMAND} -E rm -f ${SB_OUT}/replay-log.csv ${SB_OUT}/replay-commands.csv)
set_tests_properties(cli:run_replay_logs_removed PROPERTIES FIXTURES_SETUP replay_logs_removed FIXTURES_REQUIRED run_out_dir)
sb_cli_expect(run_replay_recorded RC 0
              MATCH "^replay .*recorded-trial: 20 frames at 100 ms behind the camera; the arm a DRY RUN from \\(0\\.0, 40\\.0, 100\\.0\\) mm"
                    "^replay: the recording ended after 20 of 20 frames at 100 ms"
                    "arm \\(dry run\\): [1-9][0-9]* servo commands computed \\([1-9][0-9]* goals, 0 holds; the supervisor refused 0\\), [0-9]+ heartbeats; sent to an arm: 0$"
                    "commands logged: [1-9][0-9]* -> .*replay-commands\\.csv$"
                    "perception: 20 models"
                    "${SB_CYCLE_HEAP}"
                    "idle -> wait_arm: the operator's start"
              COMMAND ${SB_BIN} run --replay ${SB_OUT}/recorded-trial --start --log ${SB_OUT}/replay-log.csv
                      --commands ${SB_OUT}/replay-commands.csv ${SB_RUN_CONFIG})
set_tests_properties(cli:run_replay_recorded PROPERTIES FIXTURES_SETUP replayed
                     FIXTURES_REQUIRED "recorded_trial;replay_logs_removed")
# The first command at 0.101 s: the operator's start powers the dry-run arm
# through the fast group, and the machine sees it enabled at its next step.
sb_cli_test(run_replay_commands_logged 0 "^0\\.101,servo_cp,0\\.0000,40\\.0000,100\\.0000,1\\.000000,"
            ${CMAKE_COMMAND} -E cat ${SB_OUT}/replay-commands.csv)
sb_cli_test(run_replay_run_log 0 ",cmd_x,cmd_y,cmd_z,commands_sent,holds_sent,kinematic_tail_mm,model_tail_mm,on_surface_mm$" ${CMAKE_COMMAND} -E cat ${SB_OUT}/replay-log.csv)
set_tests_properties(cli:run_replay_commands_logged cli:run_replay_run_log PROPERTIES FIXTURES_REQUIRED replayed)
sb_cli_test(run_replay_missing 2 "--replay: .*does-not-exist: no such directory" ${SB_BIN} run --replay ${SB_OUT}/does-not-exist --start ${SB_RUN_CONFIG})
sb_cli_test(run_replay_not_with_trials 2 "--replay runs one recording: --trials is for the simulated rig" ${SB_BIN} run --replay x --start --trials 2 ${SB_RUN_CONFIG})
sb_cli_test(run_arm_start_without_replay 2 "--arm-start is for the dry-run arm of --replay" ${SB_BIN} run --start --arm-start 0,40,100 ${SB_RUN_CONFIG})
sb_cli_test(run_replay_sim_generate 0 "digest " ${SB_BIN} sim generate --scenario trial --seed 5 --frames 6 --no-uv --out ${SB_OUT}/sim-trial-replay)
set_tests_properties(cli:run_replay_sim_generate PROPERTIES FIXTURES_SETUP sim_trial_replay FIXTURES_REQUIRED run_out_dir)
add_test(NAME cli:run_replay_sim_operator
         COMMAND ${SB_IN_ORDER} 0 "@0.2 start\\n@0.6 pause\\n@0.8 resume\\n"
                 "^replay .*sim-trial-replay: 6 frames at 200 ms"
                 "true tail [0-9]+\\.[0-9] mm"
                 "^replay: the recording ended after 6 of 6 frames at 200 ms"
                 "sent to an arm: 0$"
                 "^  0\\.20 s idle -> wait_arm: the operator's start"
                 "^  0\\.60 s [a-z_]+ -> paused: the operator's pause"
                 "^  0\\.80 s paused -> [a-z_]+: the operator's resume"
                 -- ${SB_BIN} run --replay ${SB_OUT}/sim-trial-replay ${SB_RUN_CONFIG})
set_tests_properties(cli:run_replay_sim_operator PROPERTIES FIXTURES_REQUIRED sim_trial_replay)
add_test(NAME cli:run_replay_truncated_frame_setup
         COMMAND sh -c "rm -rf ${SB_OUT}/truncated-replay && cp -r ${SB_OUT}/sim-trial-replay ${SB_OUT}/truncated-replay && truncate -s 1000 ${SB_OUT}/truncated-replay/000002_L.ppm")
set_tests_properties(cli:run_replay_truncated_frame_setup PROPERTIES FIXTURES_SETUP truncated_replay FIXTURES_REQUIRED sim_trial_replay)
sb_cli_test(run_replay_truncated_frame 2 "--replay: .*truncated-replay/sequence\\.yml: frames\\[2\\]\\.left: .*000002_L\\.ppm: raster: truncated"
            ${SB_BIN} run --replay ${SB_OUT}/truncated-replay --start ${SB_RUN_CONFIG})
set_tests_properties(cli:run_replay_truncated_frame PROPERTIES FIXTURES_REQUIRED truncated_replay)

# run --run-marker (the systemd unit's; firmware_like/systemd): a clean end
# removes the marker, a run killed mid-task leaves it, and the restart that
# finds it is held (the arm disabled, the task idle, nothing commanded, exit
# 4) until a person removes it, whatever --start or the operator's stdin
# says; a replay is held the same way.
foreach(case held_by_stale_marker held_whatever_the_operator_says clean_end_removes_marker killed_run_holds_the_restart
        marker_not_a_file replay_held_by_stale_marker)
  add_test(NAME cli:run_marker_${case}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run-marker.sh ${case} ${SB_BIN} ${SB_OUT}/run-marker ${SB_RUN_CONFIG})
  set_tests_properties(cli:run_marker_${case} PROPERTIES FIXTURES_REQUIRED run_out_dir)
endforeach()
sb_cli_test(run_marker_missing_dir 2 "--run-marker .*/no-such-dir/run-active: create: No such file or directory" ${SB_BIN} run --start --seconds 1 --run-marker ${SB_OUT}/no-such-dir/run-active ${SB_RUN_CONFIG})
sb_cli_test(run_marker_with_trials 2 "--run-marker guards one run on the rig: use it without --trials" ${SB_BIN} run --start --trials 2 --run-marker ${SB_OUT}/run-active ${SB_RUN_CONFIG})

# Outputs never destroy what suturebox did not write, never write onto their
# inputs, and a write error is an error (issue 23; no-data-loss.sh says how).
foreach(case sim_out_foreign_folder sim_out_existing_file sim_out_rerun_replaces_its_own demo_out_foreign_folder
        eval_overlays_foreign_folder reconstruct_onto_its_recording
        track_onto_its_recording reconstruct_to_dev_full reconstruct_write_error detect_same_name_in_two_folders)
  add_test(NAME cli:no_data_loss_${case}
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/no-data-loss.sh ${case} ${SB_BIN} ${SB_OUT}/no-data-loss ${SB_DEMO_SEQ}
            ${SB_OUT}/sim_a ${SB_RIG} ${SB_TRACER} ${SB_DATA}/config/detector_fixture.yml)
  set_tests_properties(cli:no_data_loss_${case} PROPERTIES FIXTURES_REQUIRED "demo_a;sim_a")
endforeach()
sb_cli_test(sim_generate_help 0 "usage: suturebox sim generate" ${SB_BIN} sim generate --help)
sb_cli_test(sim_generate_tiny_fps 2 "--fps must be a number in \\[0\\.1, 60\\]" ${SB_BIN} sim generate --scenario tiers --seed 1 --fps 1e-300 --out ${SB_OUT}/bad_fps)

# Every CLI test has the suite's time limit (tests/CMakeLists.txt): last,
# so that it covers every test above.
get_property(sb_cli_tests DIRECTORY PROPERTY TESTS)
set_tests_properties(${sb_cli_tests} PROPERTIES TIMEOUT ${SB_TEST_TIMEOUT_S})
