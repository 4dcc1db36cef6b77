sb_add_test(test_camera SOURCES test_camera.cpp LIBS sb::camera)
