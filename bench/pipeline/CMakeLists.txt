# rgbdflow_bench_pipeline: the whole five-camera graph end to end (docs/performance.md).
if(TARGET rgbdflow_core)
  add_executable(rgbdflow_bench_pipeline pipeline_bench.cpp)
  target_link_libraries(rgbdflow_bench_pipeline PRIVATE rgbdflow_core TBB::tbb ${OpenCV_LIBS} spdlog::spdlog fmt::fmt)
  target_compile_definitions(rgbdflow_bench_pipeline PRIVATE
    RGBDFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RGBDFLOW_PLUGIN_BUILD_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
  rgbdflow_warnings(rgbdflow_bench_pipeline)
endif()

# rgbdflow_bench_view: the main graph with and without the live view and one client (docs/live-view.md).
if(TARGET rgbdflow_view_server)
  add_executable(rgbdflow_bench_view view_bench.cpp)
  target_link_libraries(rgbdflow_bench_view PRIVATE rgbdflow_core rgbdflow_view_server ${OpenCV_LIBS} spdlog::spdlog fmt::fmt)
  target_compile_definitions(rgbdflow_bench_view PRIVATE
    RGBDFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}" RGBDFLOW_PLUGIN_BUILD_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
  add_dependencies(rgbdflow_bench_view rgbdflow-view)
  rgbdflow_warnings(rgbdflow_bench_view)
endif()
