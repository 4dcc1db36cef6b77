sb_add_test(test_runtime SOURCES test_schedule.cpp test_fixed_rate_loop.cpp test_safety.cpp LIBS sb::runtime sb::tracking)
