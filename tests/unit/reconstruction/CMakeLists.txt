sb_add_test(test_reconstruction SOURCES test_stereo_matching.cpp LIBS sb::reconstruction)
