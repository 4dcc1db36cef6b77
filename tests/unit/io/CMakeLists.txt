# tests of sb_io
sb_add_test(test_io_pnm SOURCES test_pnm.cpp LIBS sb::io)
sb_add_test(test_io_result_file SOURCES test_result_file.cpp LIBS sb::io sb::nurbs)
# calibration files, rectification maps, and the cv::stereoRectify oracle
sb_add_test(test_calibration SOURCES test_calibration_file.cpp test_calibration_rectifier.cpp
  LIBS sb::io sb::geometry opencv::core opencv::imgproc)
target_compile_definitions(test_calibration PRIVATE SB_CALIB_TEST_DIR="${PROJECT_SOURCE_DIR}/tests/data/calib")
if(TARGET opencv::calib3d)
  sb_add_test(test_calibration_oracle SOURCES test_calibration_oracle.cpp
    LIBS sb::io sb::geometry opencv::core opencv::imgproc opencv::calib3d)
endif()
sb_add_test(test_io_sequence SOURCES test_sequence.cpp LIBS sb::io)
# the file rules: regular inputs, bounded structured text, outputs that never
# destroy what suturebox did not write
sb_add_test(test_io_file_access SOURCES test_file_access.cpp LIBS sb::io sb::config sb::file_access)
target_compile_definitions(test_io_file_access PRIVATE SB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
