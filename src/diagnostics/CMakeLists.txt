# sb_alloc_counter: the heap-allocation counter and the allocation pool (see
# alloc_counter.hpp). Link it into an executable (tests, bench, the rig
# binary) to count its allocations; ${CMAKE_DL_LIBS} for dlsym (glibc's
# malloc_usable_size behind ours).
add_library(sb_alloc_counter STATIC alloc_counter.cpp)
target_include_directories(sb_alloc_counter PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_alloc_counter PRIVATE sb::warnings ${CMAKE_DL_LIBS})
add_library(sb::alloc_counter ALIAS sb_alloc_counter)
