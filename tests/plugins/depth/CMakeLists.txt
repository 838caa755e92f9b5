rgbdflow_add_test(rgbdflow_depth_algo_test
  SOURCES
    depth_lut_test.cpp
    temporal_filter_test.cpp
    projection_test.cpp
    depth_pipeline_test.cpp
    depth_calibration_test.cpp
  LIBS rgbdflow_depth_algo)

# Stage-level tests: the stages made from the built plugin (no graph).
if(TARGET rgbdflow-depth)
  rgbdflow_add_test(rgbdflow_depth_stages_test SOURCES depth_stages_test.cpp demand_driven_test.cpp LIBS rgbdflow_core rgbdflow_depth_algo)
  add_dependencies(rgbdflow_depth_stages_test rgbdflow-depth rgbdflow-markers)
endif()

# Lens distortion against OpenCV's calib3d (cv::projectPoints, cv::undistortPoints), an
# independent formulation; only where OpenCV has calib3d (the project itself does not need it).
if(TARGET opencv_calib3d)
  rgbdflow_add_test(rgbdflow_distortion_test SOURCES distortion_test.cpp LIBS rgbdflow_depth_algo opencv_calib3d)
endif()
