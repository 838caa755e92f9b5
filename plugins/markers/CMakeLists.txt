# rgbdflow_markers_algo: coloured-marker detection, 3D markers and robot pose (paper sec. IV.B).
# Plain library: no framework types.
rgbdflow_add_library(rgbdflow_markers_algo
  SOURCES
    src/blob_detection.cpp
    src/robot_pose.cpp
    src/marker_detector.cpp
  PUBLIC_LIBS Eigen3::Eigen ${OpenCV_LIBS})
target_include_directories(rgbdflow_markers_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# Stages that will wrap these classes (plugins/markers stage adapters, written later):
#   markers.threshold / markers.blobs -> threshold_hsv, BlobDetector (debug views, ablations)
#   markers.detect (triangle mode: MarkerSet + PoseMeasurement; single_blob param)
#                                     -> MarkerDetector (window from the tracker's prediction
#                                        via MarkerDetector::window_around)
