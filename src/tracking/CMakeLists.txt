# sb_tracking: module 4, the 3D thread model kept from frame to frame (200
# correction vectors, a least-squares update prepared once, loss detection
# and the fall-back to a fresh 3D tracing). OpenCV-free.
add_library(sb_tracking STATIC nearest_pixel_map.cpp fixed_parameter_fit.cpp thread_tracker.cpp)
target_include_directories(sb_tracking PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_tracking PUBLIC sb::core sb::nurbs sb::geometry sb::tracing sb::reconstruction PRIVATE sb::warnings)
add_library(sb::tracking ALIAS sb_tracking)
