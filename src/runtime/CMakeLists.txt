# sb_runtime: the control box's fixed-rate loop (issue 7): the schedule as
# data, rate groups on absolute deadlines, always-on timing statistics,
# overrun and slip accounting, lockstep and real-time (one thread per group)
# modes, and the process's real-time requests. OpenCV-free.
find_package(Threads REQUIRED)
add_library(sb_runtime STATIC schedule.cpp fixed_rate_loop.cpp realtime.cpp safety_supervisor.cpp fast_group.cpp)
target_include_directories(sb_runtime PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_runtime PUBLIC sb::core sb::hal Threads::Threads PRIVATE sb::warnings)
add_library(sb::runtime ALIAS sb_runtime)
