# The baseline (plugin rgbdflow-baseline): the per-camera depth and marker work written "the
# obvious way", one OpenCV call per step over the whole frame where OpenCV has one, a plain loop
# where it has none (the project's normal flags, no target_clones). They exist to be measured against
# depth.pipeline and markers.detect (bench/pipeline, bench/baseline, docs/performance.md); the
# graph graphs/five_kinect_baseline.json swaps them in.
# rgbdflow_baseline_algo: the steps (BaselineDepth, BaselineMarkers), a plain library that the
# stages run and bench/baseline times step by step.
if(TARGET rgbdflow_depth_algo AND TARGET rgbdflow_markers_algo)
  rgbdflow_add_library(rgbdflow_baseline_algo
    SOURCES src/baseline_depth.cpp src/baseline_markers.cpp
    PUBLIC_LIBS rgbdflow_depth_algo rgbdflow_markers_algo)
endif()
if(TARGET rgbdflow_core AND TARGET rgbdflow_baseline_algo)
  rgbdflow_add_plugin(rgbdflow-baseline
    SOURCES src/baseline_depth_stage.cpp src/baseline_markers_stage.cpp
    LIBS rgbdflow_baseline_algo)
  # pipeline_stage_base.hpp: depth.pipeline's parameter declaration, shared by baseline.depth.
  target_include_directories(rgbdflow-baseline PRIVATE ${PROJECT_SOURCE_DIR}/plugins/depth/src)
endif()
