rgbdflow_add_test(rgbdflow_markers_algo_test
  SOURCES
    blob_detection_test.cpp
    robot_pose_test.cpp
    marker_detector_test.cpp
    tum_data_test.cpp
  LIBS rgbdflow_markers_algo rgbdflow_depth_algo)
