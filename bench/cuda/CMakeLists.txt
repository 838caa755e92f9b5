# rgbdflow_bench_cuda: camera-frames/s of depth + markers on the GPU (N cameras, N streams) and
# of the CPU stages (one thread, all threads) on the same simulated frames, in one run.
if(NOT TARGET rgbdflow_cuda)
  return()
endif()
add_executable(rgbdflow_bench_cuda cuda_bench.cpp)
target_link_libraries(rgbdflow_bench_cuda PRIVATE rgbdflow_cuda rgbdflow_sim TBB::tbb)
rgbdflow_warnings(rgbdflow_bench_cuda)
