# Tests of sb_nurbs (see docs/nurbs.md).
sb_add_test(test_nurbs
  SOURCES
    test_basis.cpp
    test_curve.cpp
    test_parametrize.cpp
    test_fit.cpp
    test_arc_length.cpp
    test_closest_point.cpp
    test_no_alloc.cpp
  LIBS sb::nurbs)
