# sb_reconstruction: stereo matching of 2D thread splines and the 3D thread
# model of module 3 (tracking, module 4, joins it later). OpenCV-free.
add_library(sb_reconstruction STATIC stereo_matching.cpp thread_reconstructor.cpp stereo_tracing.cpp)
target_include_directories(sb_reconstruction PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_reconstruction PUBLIC sb::core sb::nurbs sb::geometry sb::tracing PRIVATE sb::warnings)
add_library(sb::reconstruction ALIAS sb_reconstruction)
