sb_add_test(test_tracing SOURCES test_thread_tracer.cpp LIBS sb::tracing)
# Recorded probability maps (crops of the learned detector's output on the
# generated test set, tools/eval/reconstruction-table.sh), read by the test
# itself: sb::io is not in the OpenCV-free (aarch64) build.
target_compile_definitions(test_tracing PRIVATE SB_TRACING_TEST_DIR="${PROJECT_SOURCE_DIR}/tests/data/tracing")
