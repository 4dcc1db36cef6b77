# sb_nurbs: see include/suturebox/nurbs/ and docs/nurbs.md. Header-only
# (everything is templated on dimension, capacity and degree); Eigen and
# sb::core only, so it builds for the aarch64 rig computers too.
add_library(sb_nurbs INTERFACE)
target_link_libraries(sb_nurbs INTERFACE sb::core)
add_library(sb::nurbs ALIAS sb_nurbs)
