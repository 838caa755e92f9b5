# Tests of plugins/dds: conversions and the stamp synchroniser on their own, the stages through
# the built plugin on loopback, and an independent decoder (npm @foxglove/rosmsg2-serialization)
# for the bytes of a published fused pose and /tf_static message. Each test process uses a domain id and topic prefix of
# its own (dds_test_util.hpp), so CTest may run them in parallel.
if(TARGET rgbdflow-dds)
  rgbdflow_add_test(dds_convert_test SOURCES convert_test.cpp sync_test.cpp LIBS rgbdflow_dds)
  rgbdflow_add_test(dds_stage_test SOURCES dds_stage_test.cpp LIBS rgbdflow_dds rgbdflow_core GTest::gmock)
  add_dependencies(dds_stage_test rgbdflow-dds)
  # Another process that writes malformed CameraEstimate_ samples between valid ones (dds_stage_test).
  add_executable(dds_malformed_writer malformed_writer.cpp)
  target_link_libraries(dds_malformed_writer PRIVATE rgbdflow_dds)
  rgbdflow_warnings(dds_malformed_writer)
  add_dependencies(dds_stage_test dds_malformed_writer)
  target_compile_definitions(dds_stage_test PRIVATE RGBDFLOW_MALFORMED_WRITER="$<TARGET_FILE:dds_malformed_writer>")

  # The bytes of a PoseWithCovarianceStamped and the TFMessage published by dds.publish_pose, decoded by node.
  add_executable(dds_capture_pose capture_pose.cpp)
  target_link_libraries(dds_capture_pose PRIVATE rgbdflow_dds rgbdflow_core)
  target_include_directories(dds_capture_pose PRIVATE "${PROJECT_SOURCE_DIR}/tests/support")
  target_compile_definitions(dds_capture_pose PRIVATE RGBDFLOW_TEST_PLUGIN_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
  rgbdflow_warnings(dds_capture_pose)
  add_dependencies(dds_capture_pose rgbdflow-dds)
  add_test(NAME dds.decode_pose_foxglove
    COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/decode_pose_test.sh $<TARGET_FILE:dds_capture_pose>
            ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/decode)
  set_tests_properties(dds.decode_pose_foxglove PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
