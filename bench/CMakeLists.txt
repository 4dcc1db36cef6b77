# sb_bench: benchmark cases of the cycle's numerical kernels, run by
# `suturebox bench` (JSON on stdout). Figures are data, never test verdicts.
add_library(sb_bench STATIC nurbs_bench.cpp geometry_bench.cpp io_bench.cpp sim_render_bench.cpp sim_physics_bench.cpp detector_bench.cpp tracing_bench.cpp tracking_bench.cpp tailshorten_bench.cpp bench_report.cpp)
target_include_directories(sb_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sb_bench PUBLIC sb::nurbs sb::geometry sb::io sb::sim_render sb::sim_physics sb::sim_scenario sb::detection sb::tracing sb::reconstruction sb::tracking sb::tailshorten sb::alloc_counter PRIVATE sb::warnings)
# detector_bench finds models/ (the real U-Net) or the test fixture in the source tree.
target_compile_definitions(sb_bench PUBLIC SB_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
