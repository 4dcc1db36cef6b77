# sb_tailshorten: module 5, the tail-shortening state machine, its geometry
# on the thread model, and its task and command source in the loop.
# OpenCV-free and simulator-free: it reads only the tracker's model, the
# arm's measured pose and the clock (tests/unit/tailshorten checks what it links).
add_library(sb_tailshorten STATIC thread_geometry.cpp tail_shortening.cpp tail_shortening_task.cpp)
target_include_directories(sb_tailshorten PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_tailshorten PUBLIC sb::core sb::nurbs sb::reconstruction sb::hal sb::runtime PRIVATE sb::warnings)
add_library(sb::tailshorten ALIAS sb_tailshorten)
