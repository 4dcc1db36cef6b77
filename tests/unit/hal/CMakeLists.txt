sb_add_test(test_hal SOURCES test_clock.cpp LIBS sb::hal)
