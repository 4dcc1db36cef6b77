# sb_reconstruction: stereo matching of 2D thread splines and, in later work,
# the 3D tracing and tracking of modules 3 and 4. OpenCV-free.
add_library(sb_reconstruction STATIC stereo_matching.cpp)
target_include_directories(sb_reconstruction PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_reconstruction PUBLIC sb::core PRIVATE sb::warnings)
add_library(sb::reconstruction ALIAS sb_reconstruction)
