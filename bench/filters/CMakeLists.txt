# Google Benchmark of one robust filter step and one Kalman step on the 6-state model, and of
# covariance intersection of 5 estimates.
add_executable(rgbdflow_filters_bench filters_bench.cpp)
target_link_libraries(rgbdflow_filters_bench PRIVATE rgbdflow_filters_algo rgbdflow_fusion_algo
                      benchmark::benchmark)
rgbdflow_warnings(rgbdflow_filters_bench)
