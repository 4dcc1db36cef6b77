# Tests of sb_nurbs (see docs/nurbs.md).
sb_add_test(test_nurbs
  SOURCES
    test_curve.cpp
  LIBS sb::nurbs)
