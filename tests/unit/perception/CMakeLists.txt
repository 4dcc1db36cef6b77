# The perception rate group inside the loop: the real U-Net (models/) and the
# tracker on simulated frames, beside the fast group (issue 7).
sb_add_test(test_runtime_perception SOURCES test_perception_task.cpp
  LIBS sb::perception sb::runtime sb::sim_scenario sb::alloc_counter)
target_compile_definitions(test_runtime_perception PRIVATE SB_MODEL_DIR="${PROJECT_SOURCE_DIR}/models")
