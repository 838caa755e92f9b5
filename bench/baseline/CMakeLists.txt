# rgbdflow_bench_baseline: each step of baseline.depth and baseline.markers on one 640 x 480
# camera-frame, and each whole (docs/performance.md, "The baseline stages").
if(TARGET rgbdflow_baseline_algo)
  add_executable(rgbdflow_bench_baseline baseline_bench.cpp)
  target_link_libraries(rgbdflow_bench_baseline PRIVATE rgbdflow_baseline_algo benchmark::benchmark)
  rgbdflow_warnings(rgbdflow_bench_baseline)
endif()
