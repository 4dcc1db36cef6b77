sb_add_test(test_hal SOURCES test_clock.cpp test_linux_watchdog.cpp test_can.cpp LIBS sb::hal)
