# baseline.depth and baseline.markers run by hand from the built plugins (no graph).
if(TARGET rgbdflow-baseline AND TARGET rgbdflow-depth AND TARGET rgbdflow-markers)
  rgbdflow_add_test(rgbdflow_baseline_stages_test SOURCES baseline_stages_test.cpp LIBS rgbdflow_core ${OpenCV_LIBS})
  target_compile_definitions(rgbdflow_baseline_stages_test PRIVATE RGBDFLOW_TEST_PLUGIN_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
  add_dependencies(rgbdflow_baseline_stages_test rgbdflow-baseline rgbdflow-depth rgbdflow-markers)
endif()
