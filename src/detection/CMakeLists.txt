# sb_detection: module 1, thread detection. The paper's HSV colour-threshold
# baseline and the mask metrics (IoU, precision, recall); the ThreadDetector
# implementations: ThresholdDetector (HSV) and NetworkDetector (the U-Net on
# OpenCV dnn, tiles planned by the OpenCV-free TilePlanner); the LUV label
# extraction (UvLabeler). OpenCV core,
# imgproc, dnn.
add_library(sb_detection STATIC hsv_threshold.cpp mask_metrics.cpp threshold_detector.cpp tile_planner.cpp network_detector.cpp uv_labeler.cpp)
target_include_directories(sb_detection PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(sb_detection PUBLIC sb::core sb::file_access sb::alloc_counter opencv::core opencv::imgproc opencv::dnn PRIVATE sb::warnings)
add_library(sb::detection ALIAS sb_detection)
