rgbdflow_add_test(rgbdflow_calib_algo_test
  SOURCES rig_calibration_test.cpp observations_test.cpp
  LIBS rgbdflow_calib_algo)
if(TARGET rgbdflow-calib)
  rgbdflow_add_test(rgbdflow_calib_stage_test SOURCES observations_stage_test.cpp
    LIBS rgbdflow_calib_algo rgbdflow_core)
  add_dependencies(rgbdflow_calib_stage_test rgbdflow-calib)
endif()
