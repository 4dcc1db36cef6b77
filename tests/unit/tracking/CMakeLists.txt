sb_add_test(test_tracking SOURCES test_nearest_pixel_map.cpp test_fixed_parameter_fit.cpp test_thread_tracker.cpp LIBS sb::tracking)
