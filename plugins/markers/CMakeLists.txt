# rgbdflow_markers_algo: coloured-marker detection, 3D markers and robot pose (paper sec. IV.B).
# Plain library: no framework types.
rgbdflow_add_library(rgbdflow_markers_algo
  SOURCES
    src/blob_detection.cpp
    src/robot_pose.cpp
    src/marker_detector.cpp
  PUBLIC_LIBS Eigen3::Eigen ${OpenCV_LIBS})
target_include_directories(rgbdflow_markers_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# The stage (plugin rgbdflow-markers): markers.detect over MarkerDetector, with a search window
# predicted from the last detections.
if(TARGET rgbdflow_core)
  rgbdflow_add_plugin(rgbdflow-markers SOURCES src/detect_stage.cpp LIBS rgbdflow_markers_algo spdlog::spdlog fmt::fmt)
endif()
