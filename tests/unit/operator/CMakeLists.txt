sb_add_test(test_operator SOURCES test_operator_console.cpp LIBS sb::operator sb::alloc_counter)
