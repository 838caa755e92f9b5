# Google Benchmark programs: per-stage kernels at 640 x 480, framework overhead, whole graphs.
find_package(benchmark REQUIRED)
rgbdflow_add_component(core)
rgbdflow_add_component(capture)
rgbdflow_add_component(depth)
rgbdflow_add_component(markers)
rgbdflow_add_component(filters)
rgbdflow_add_component(pipeline)
rgbdflow_add_component(cuda)
