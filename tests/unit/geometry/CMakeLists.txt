# Tests of sb_geometry (OpenCV-free; they also build for aarch64). The
# agreement with cv::stereoRectify lives in tests/unit/io/test_calibration_oracle.cpp,
# which is built only with OpenCV.
sb_add_test(test_geometry
  SOURCES test_rotation_distortion.cpp test_stereo_rectify.cpp test_rectified_stereo.cpp
  LIBS sb::geometry)
