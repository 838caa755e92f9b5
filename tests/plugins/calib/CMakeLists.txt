rgbdflow_add_test(rgbdflow_calib_algo_test
  SOURCES rig_calibration_test.cpp observations_test.cpp
  LIBS rgbdflow_calib_algo)
