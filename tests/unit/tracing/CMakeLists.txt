sb_add_test(test_tracing SOURCES test_thread_tracer.cpp LIBS sb::tracing)
