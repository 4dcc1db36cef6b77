# sb_sim_render: the simulated stereo camera's renderer (visible pair, UV
# pair, ground-truth masks). OpenCV-free. -O3 in every build type: the
# renderer is per-pixel work, and the tests run it at full size even in
# Debug; results stay bit-identical between builds of the same type.
add_library(sb_sim_render STATIC
  static_scene.cpp
  stereo_renderer.cpp)
target_link_libraries(sb_sim_render PUBLIC sb::sim_world sb::core PRIVATE sb::warnings)
target_compile_options(sb_sim_render PRIVATE -O3)
add_library(sb::sim_render ALIAS sb_sim_render)
