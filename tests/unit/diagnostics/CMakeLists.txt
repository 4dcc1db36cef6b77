# The allocation pool of sb_alloc_counter (the counter's own tests are in
# tests/unit/core/test_alloc_counter.cpp). One process reserves one pool, so
# the cases share it; the exhaustion case comes last (it carves the rest).
sb_add_test(test_alloc_pool SOURCES test_alloc_pool.cpp LIBS sb::alloc_counter)
