rgbdflow_add_test(rgbdflow_filters_algo_test
  SOURCES
    robust_hinf_filter_test.cpp
    kalman_filter_test.cpp
    motion_model_test.cpp
    filter_replay_test.cpp
    alloc_counter.cpp
  LIBS rgbdflow_filters_algo)

# Stage tests (filters.robust_hinf / kalman / none through the built plugin) and the tuning.
if(TARGET rgbdflow-filters)
  rgbdflow_add_test(rgbdflow_filters_stage_test
    SOURCES filter_stage_test.cpp tuning_stage_test.cpp track_filter_motion_test.cpp track_filter_share_test.cpp
      track_filter_imm_test.cpp
    LIBS rgbdflow_core rgbdflow_filters_track)
  add_dependencies(rgbdflow_filters_stage_test rgbdflow-filters)
endif()
