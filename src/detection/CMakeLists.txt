# sb_detection: module 1, thread detection. Today the paper's HSV
# colour-threshold baseline and the mask metrics (IoU, precision, recall);
# the U-Net detector joins it (issue 4). OpenCV core/imgproc.
add_library(sb_detection STATIC hsv_threshold.cpp mask_metrics.cpp)
target_include_directories(sb_detection PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_detection PUBLIC sb::core opencv::core opencv::imgproc PRIVATE sb::warnings)
add_library(sb::detection ALIAS sb_detection)
