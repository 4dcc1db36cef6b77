sb_add_test(test_camera SOURCES test_camera.cpp LIBS sb::camera)
target_compile_definitions(test_camera PRIVATE SB_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
