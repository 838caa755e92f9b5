add_executable(rgbdflow_bench_markers markers_bench.cpp)
target_link_libraries(rgbdflow_bench_markers PRIVATE rgbdflow_markers_algo benchmark::benchmark
  $<$<TARGET_EXISTS:rgbdflow_sim>:rgbdflow_sim> rgbdflow_depth_algo)
rgbdflow_warnings(rgbdflow_bench_markers)
