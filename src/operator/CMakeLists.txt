# sb_operator: the operator's terminal (start, pause, resume, stop, reset,
# quit from stdin, never blocking the loop). POSIX only: no OpenCV, no
# simulator, so the rig's ARM build has it too.
add_library(sb_operator STATIC operator_console.cpp)
target_include_directories(sb_operator PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_operator PRIVATE sb::warnings)
add_library(sb::operator ALIAS sb_operator)
