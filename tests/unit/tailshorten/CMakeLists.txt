sb_add_test(test_tailshorten SOURCES test_tail_shortening.cpp LIBS sb::tailshorten sb::alloc_counter)
