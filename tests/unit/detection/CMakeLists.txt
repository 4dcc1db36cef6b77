sb_add_test(test_detection SOURCES test_hsv_threshold.cpp LIBS sb::detection)
