# rgbdflow_bench_pipeline: the whole five-camera graph end to end (docs/performance.md).
if(TARGET rgbdflow_core)
  add_executable(rgbdflow_bench_pipeline pipeline_bench.cpp)
  target_link_libraries(rgbdflow_bench_pipeline PRIVATE rgbdflow_core TBB::tbb ${OpenCV_LIBS} spdlog::spdlog fmt::fmt)
  target_compile_definitions(rgbdflow_bench_pipeline PRIVATE
    RGBDFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RGBDFLOW_PLUGIN_BUILD_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
  rgbdflow_warnings(rgbdflow_bench_pipeline)
endif()
