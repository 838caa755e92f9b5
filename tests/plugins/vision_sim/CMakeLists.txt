# The vision stages (depth.*, markers.detect) on simulated frames with ground truth
# (rgbdflow_sim used directly, no capture stage) and on the TUM sample.
if(TARGET rgbdflow-depth AND TARGET rgbdflow-markers AND TARGET rgbdflow_sim)
  rgbdflow_add_test(rgbdflow_vision_sim_test
    SOURCES depth_sim_test.cpp markers_sim_test.cpp distortion_sim_test.cpp tum_stage_test.cpp
    LIBS rgbdflow_core rgbdflow_sim rgbdflow_depth_algo ${OpenCV_LIBS})
  add_dependencies(rgbdflow_vision_sim_test rgbdflow-depth rgbdflow-markers)
endif()
