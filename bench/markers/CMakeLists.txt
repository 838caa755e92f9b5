add_executable(rgbdflow_bench_markers markers_bench.cpp)
target_link_libraries(rgbdflow_bench_markers PRIVATE rgbdflow_markers_algo benchmark::benchmark)
# The simulated-lab frame benchmarks need the simulator and the depth pipeline.
if(TARGET rgbdflow_sim AND TARGET rgbdflow_depth_algo)
  target_link_libraries(rgbdflow_bench_markers PRIVATE rgbdflow_sim rgbdflow_depth_algo)
  target_compile_definitions(rgbdflow_bench_markers PRIVATE RGBDFLOW_BENCH_SIM_LAB)
endif()
rgbdflow_warnings(rgbdflow_bench_markers)
