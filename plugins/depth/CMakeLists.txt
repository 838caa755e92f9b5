# rgbdflow_depth_algo: per-camera depth algorithms (LUT, temporal filter, back-projection,
# registration, fused pipeline, calibration fit). Plain library: no framework types.
rgbdflow_add_library(rgbdflow_depth_algo
  SOURCES
    src/depth_lut.cpp
    src/temporal_filter.cpp
    src/projection.cpp
    src/depth_pipeline.cpp
    src/depth_calibration.cpp
  PUBLIC_LIBS Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
target_include_directories(rgbdflow_depth_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# The CLI `rgbdflow calibrate-depth` uses read_depth_pairs, fit_depth_corrections, format_table2.

# The stages (plugin rgbdflow-depth): depth.pipeline (fused, the default) and the separate steps
# depth.from_raw -> depth.validity -> depth.correction -> depth.temporal_filter -> depth.project.
if(TARGET rgbdflow_core)
  rgbdflow_add_plugin(rgbdflow-depth
    SOURCES src/pipeline_stage.cpp src/from_raw_stage.cpp src/validity_stage.cpp
            src/correction_stage.cpp src/temporal_filter_stage.cpp src/project_stage.cpp
    LIBS rgbdflow_depth_algo)
endif()
