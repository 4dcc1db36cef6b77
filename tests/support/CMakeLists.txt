# Test support: Catch2's main, and the heap-allocation counter used to prove
# that cycle code does not allocate.
add_library(sb_test_main STATIC catch_main.cpp)
target_include_directories(sb_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sb_test_main PUBLIC Catch2::Catch2 sb::core sb::alloc_counter PRIVATE sb::warnings)
