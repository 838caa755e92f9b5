rgbdflow_add_test(rgbdflow_filters_algo_test
  SOURCES
    robust_hinf_filter_test.cpp
    kalman_filter_test.cpp
    motion_model_test.cpp
    filter_replay_test.cpp
    alloc_counter.cpp
  LIBS rgbdflow_filters_algo)
