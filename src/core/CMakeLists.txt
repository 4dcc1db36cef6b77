# sb_core: error values, Result, fixed-capacity containers, units. No OpenCV.
add_library(sb_core INTERFACE)
target_include_directories(sb_core INTERFACE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_core INTERFACE Eigen3::Eigen)
add_library(sb::core ALIAS sb_core)
