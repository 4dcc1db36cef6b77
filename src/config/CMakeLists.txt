# sb_config: checked start-up configuration files (cv::FileStorage, core only).
add_library(sb_config STATIC config_file.cpp)
target_include_directories(sb_config PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_config PUBLIC sb::core PRIVATE sb::file_access opencv::core sb::warnings)
add_library(sb::config ALIAS sb_config)
