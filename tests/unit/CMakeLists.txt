# One folder of tests per library; each folder's CMakeLists calls sb_add_test.
add_subdirectory(core)
add_subdirectory(nurbs)
add_subdirectory(geometry)
add_subdirectory(hal)
if(SUTUREBOX_WITH_OPENCV)
  add_subdirectory(config)
  add_subdirectory(io)
endif()
