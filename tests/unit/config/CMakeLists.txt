sb_add_test(test_config SOURCES test_config_file.cpp LIBS sb::config)
