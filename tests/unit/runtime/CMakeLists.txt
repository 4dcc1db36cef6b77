sb_add_test(test_runtime SOURCES test_schedule.cpp test_fixed_rate_loop.cpp test_safety.cpp test_safety_realtime.cpp test_realtime.cpp LIBS sb::runtime sb::tracking)
