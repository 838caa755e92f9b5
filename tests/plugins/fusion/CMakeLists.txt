rgbdflow_add_test(rgbdflow_fusion_algo_test
  SOURCES covariance_intersection_test.cpp ../filters/alloc_counter.cpp
  LIBS rgbdflow_fusion_algo)
target_include_directories(rgbdflow_fusion_algo_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../filters)
