# The rig application: one binary, `suturebox`, with subcommands (main.cpp).

# The figures of `suturebox eval reconstruction` (offline evaluation code),
# a library of its own so the unit tests (tests/unit/evaluation) link it.
add_library(sb_eval_metrics STATIC reconstruction_metrics.cpp)
target_include_directories(sb_eval_metrics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sb_eval_metrics PUBLIC sb::core sb::geometry Eigen3::Eigen PRIVATE opencv::core opencv::imgproc sb::warnings)
add_library(sb::eval_metrics ALIAS sb_eval_metrics)

add_executable(suturebox
  main.cpp
  rig_config.cpp
  cmd_version.cpp
  cmd_calib.cpp
  cmd_check_seq.cpp
  cmd_demo.cpp
  cmd_bench.cpp
  cmd_sim.cpp
  cmd_label.cpp
  cmd_detect.cpp
  cmd_reconstruct.cpp
  cmd_track.cpp
  cmd_jitter.cpp
  cmd_run.cpp
  trial_run.cpp
  control_box.cpp
  replay_run.cpp
  sequence_recording.cpp
  sim_calibration.cpp
  run_marker.cpp
  perception_run.cpp
  tracking_config.cpp
  detector_run.cpp
  tracer_config.cpp
  cmd_eval_reconstruction.cpp
  derived_sequence.cpp
  detection_config.cpp)
target_compile_definitions(suturebox PRIVATE SUTUREBOX_VERSION="${PROJECT_VERSION}")
target_link_libraries(suturebox PRIVATE
  sb::core sb::nurbs sb::geometry sb::reconstruction sb::tracking sb::runtime sb::tailshorten sb::operator sb::perception sb::camera sb::hal sb::config sb::io sb::detection sb::sim_scenario sb_bench sb::alloc_counter sb::eval_metrics
  opencv::core opencv::imgproc sb::warnings)

# `cmake --install`: the binary, and its data as the binary looks for it
# (paths relative to the working directory, as in the source tree): the
# example configs under share/suturebox/firmware_like/config and the model
# under share/suturebox/models, so `cd PREFIX/share/suturebox && suturebox
# run` works, and a rig's own configs can point at the installed model.
include(GNUInstallDirs)
install(TARGETS suturebox RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/firmware_like/config/
        DESTINATION ${CMAKE_INSTALL_DATADIR}/suturebox/firmware_like/config FILES_MATCHING PATTERN "*.yml")
install(FILES ${PROJECT_SOURCE_DIR}/models/thread-unet.onnx ${PROJECT_SOURCE_DIR}/models/thread-unet.yml
              ${PROJECT_SOURCE_DIR}/models/MODEL_CARD.md
        DESTINATION ${CMAKE_INSTALL_DATADIR}/suturebox/models)

# The rig control computer's service (firmware_like/systemd, docs/runtime.md):
# the unit under lib/systemd/system, its user (sysusers.d), the udev rule
# that gives that user the watchdog and cpu_dma_latency, and an example of
# /etc/default/suturebox. The unit names the binary and the share folder by
# their installed paths, so it is written at install time, for the prefix
# that `cmake --install --prefix` gives (not the one configured). systemd
# and udev look for their files under /usr/lib and /lib, not /usr/local:
# the rig installs with --prefix /usr.
set(SB_SYSTEMD_DIR ${PROJECT_SOURCE_DIR}/firmware_like/systemd)
install(CODE "
  set(SB_BINDIR \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}\")
  set(SB_DATADIR \"\${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_DATADIR}\")
  configure_file(\"${SB_SYSTEMD_DIR}/suturebox.service.in\" \"${CMAKE_CURRENT_BINARY_DIR}/systemd/suturebox.service\" @ONLY)
  file(INSTALL \"${CMAKE_CURRENT_BINARY_DIR}/systemd/suturebox.service\"
       DESTINATION \"\${CMAKE_INSTALL_PREFIX}/lib/systemd/system\")
")
install(FILES ${SB_SYSTEMD_DIR}/suturebox.sysusers DESTINATION lib/sysusers.d RENAME suturebox.conf)
install(FILES ${SB_SYSTEMD_DIR}/60-suturebox.rules DESTINATION lib/udev/rules.d)
install(FILES ${SB_SYSTEMD_DIR}/suturebox.default DESTINATION ${CMAKE_INSTALL_DATADIR}/suturebox/systemd)
