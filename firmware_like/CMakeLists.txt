# The rig application: one binary, `suturebox`, with subcommands (main.cpp).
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
  derived_sequence.cpp
  detection_config.cpp)
target_compile_definitions(suturebox PRIVATE SUTUREBOX_VERSION="${PROJECT_VERSION}")
target_link_libraries(suturebox PRIVATE
  sb::core sb::nurbs sb::geometry sb::reconstruction sb::hal sb::config sb::io sb::detection sb::sim_scenario sb_bench sb::alloc_counter
  opencv::core opencv::imgproc sb::warnings)
