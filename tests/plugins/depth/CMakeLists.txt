rgbdflow_add_test(rgbdflow_depth_algo_test
  SOURCES
    depth_lut_test.cpp
    temporal_filter_test.cpp
    projection_test.cpp
    depth_pipeline_test.cpp
    depth_calibration_test.cpp
  LIBS rgbdflow_depth_algo)
