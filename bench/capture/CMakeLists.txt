# Simulator speed: five-camera ticks/s (depth + colour, 640 x 480).
add_executable(bench_capture_sim sim_bench.cpp)
target_link_libraries(bench_capture_sim PRIVATE rgbdflow_sim benchmark::benchmark)
