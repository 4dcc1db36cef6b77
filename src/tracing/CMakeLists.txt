# sb_tracing: module 2, the analytic 2D thread tracer (the paper's
# Algorithm 1): probability map in, one ordered sub-pixel trace out.
# OpenCV-free, allocation-free after create().
add_library(sb_tracing STATIC thread_tracer.cpp)
target_include_directories(sb_tracing PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_tracing PUBLIC sb::core PRIVATE sb::geometry sb::warnings)
add_library(sb::tracing ALIAS sb_tracing)
option(SUTUREBOX_TRACER_DEBUG "print the tracer's segments and chains on stderr (developer aid)" OFF)
if(SUTUREBOX_TRACER_DEBUG)
  target_compile_definitions(sb_tracing PRIVATE SUTUREBOX_TRACER_DEBUG)
endif()
