# rgbdflow_calib_algo: the rig's camera-to-world transforms from the robot's markers (pairwise
# absolute orientation, a spanning tree, a joint Ceres refinement, the gauge) and the marker
# observations file. Plain library: no framework types. `rgbdflow calibrate-rig` uses it.
find_package(Ceres 2 REQUIRED)
rgbdflow_add_library(rgbdflow_calib_algo
  SOURCES
    src/rig_calibration.cpp
    src/observations.cpp
  PUBLIC_LIBS Eigen3::Eigen fmt::fmt
  PRIVATE_LIBS Ceres::ceres)
target_include_directories(rgbdflow_calib_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# The stage (plugin rgbdflow-calib): calib.observations writes what calibrate-rig reads.
if(TARGET rgbdflow_core)
  rgbdflow_add_plugin(rgbdflow-calib SOURCES src/observations_stage.cpp LIBS rgbdflow_calib_algo)
endif()
