# Tests of the simulator library (plugins/capture/src/sim).
foreach(t scene motion simulator lab_layout calibration)
  rgbdflow_add_test(capture_sim_${t}_test SOURCES sim_${t}_test.cpp LIBS rgbdflow_sim ${OpenCV_LIBS})
endforeach()
