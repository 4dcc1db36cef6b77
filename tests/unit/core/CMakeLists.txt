sb_add_test(test_core SOURCES test_result.cpp test_fixed_vector.cpp test_alloc_counter.cpp test_angle.cpp LIBS sb::core)
