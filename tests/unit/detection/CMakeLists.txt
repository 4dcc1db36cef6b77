sb_add_test(test_detection SOURCES test_hsv_threshold.cpp LIBS sb::detection)
# ThreadDetector implementations: the HSV adapter, the tile geometry, and the
# network detector on the tiny U-Net fixture (tests/data/detector/make-fixture.py).
sb_add_test(test_threshold_detector SOURCES test_threshold_detector.cpp LIBS sb::detection)
sb_add_test(test_tile_planner SOURCES test_tile_planner.cpp LIBS sb::detection)
sb_add_test(test_network_detector SOURCES test_network_detector.cpp LIBS sb::detection opencv::dnn)
target_compile_definitions(test_network_detector PRIVATE SB_DETECTOR_TEST_DIR="${PROJECT_SOURCE_DIR}/tests/data/detector")
# LUV label extraction from UV-light images (suturebox label).
sb_add_test(test_uv_labeler SOURCES test_uv_labeler.cpp LIBS sb::detection)
# A forward that overflows the allocation pool is an error (its own process: a one-page pool).
sb_add_test(test_pool_overflow SOURCES test_pool_overflow.cpp LIBS sb::detection opencv::dnn)
target_compile_definitions(test_pool_overflow PRIVATE SB_DETECTOR_TEST_DIR="${PROJECT_SOURCE_DIR}/tests/data/detector")
