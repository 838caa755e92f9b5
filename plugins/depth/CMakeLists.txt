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

# Stages that will wrap these classes (plugins/depth stage adapters, written later):
#   depth.validity, depth.correction   -> DepthLut (switches in DepthLutOptions)
#   depth.temporal_filter              -> TemporalDepthFilter
#   depth.back_project                 -> back_project()
#   depth.register_colour              -> ColourRegistration
#   depth.pipeline (fused, default)    -> DepthPipeline
#   CLI `rgbdflow calibrate-depth`     -> read_depth_pairs, fit_depth_corrections, format_table2
