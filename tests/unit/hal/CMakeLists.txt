sb_add_test(test_hal SOURCES test_clock.cpp test_watchdog_and_fakes.cpp test_can.cpp test_dry_run_link.cpp test_link_lock.cpp LIBS sb::hal sb::alloc_counter)
