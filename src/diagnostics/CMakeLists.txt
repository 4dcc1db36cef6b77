# sb_alloc_counter: the heap-allocation counter (see alloc_counter.hpp). Link it
# into an executable (tests, bench, the rig binary) to count its allocations.
add_library(sb_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(sb_alloc_counter PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_alloc_counter PRIVATE sb::warnings)
add_library(sb::alloc_counter ALIAS sb_alloc_counter)
