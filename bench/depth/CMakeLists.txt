add_executable(rgbdflow_bench_depth depth_bench.cpp)
target_link_libraries(rgbdflow_bench_depth PRIVATE rgbdflow_depth_algo benchmark::benchmark)
rgbdflow_warnings(rgbdflow_bench_depth)

# The same benchmarks with the depth kernels built without multiversioning (x86-64 baseline
# only, as before target_clones): the before/after of docs/performance.md in one run.
add_executable(rgbdflow_bench_depth_nomv depth_bench.cpp
  ${PROJECT_SOURCE_DIR}/plugins/depth/src/depth_lut.cpp ${PROJECT_SOURCE_DIR}/plugins/depth/src/temporal_filter.cpp
  ${PROJECT_SOURCE_DIR}/plugins/depth/src/projection.cpp ${PROJECT_SOURCE_DIR}/plugins/depth/src/depth_pipeline.cpp)
target_include_directories(rgbdflow_bench_depth_nomv PRIVATE ${PROJECT_SOURCE_DIR}/plugins/depth/include ${PROJECT_SOURCE_DIR}/core/include)
target_link_libraries(rgbdflow_bench_depth_nomv PRIVATE Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json benchmark::benchmark)
target_compile_definitions(rgbdflow_bench_depth_nomv PRIVATE RGBDFLOW_NO_MULTIVERSIONING)
rgbdflow_warnings(rgbdflow_bench_depth_nomv)
rgbdflow_fast_math(rgbdflow_bench_depth_nomv)
