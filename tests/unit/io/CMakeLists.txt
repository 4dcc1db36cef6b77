# tests of sb_io
sb_add_test(test_io_pnm SOURCES test_pnm.cpp LIBS sb::io)
sb_add_test(test_io_result_file SOURCES test_result_file.cpp LIBS sb::io)
