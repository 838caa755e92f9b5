# plugins/capture: capture stages. The simulator's algorithm library (no framework types) is
# rgbdflow_sim; the stage plugin is added by the framework.
rgbdflow_add_library(rgbdflow_sim
  SOURCES src/sim/scene.cpp src/sim/motion.cpp src/sim/simulator.cpp src/sim/lab_layout.cpp
          src/sim/calibration.cpp
  PUBLIC_LIBS Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json
  PRIVATE_LIBS TBB::tbb)
target_include_directories(rgbdflow_sim PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# Stages that will wrap this library:
#   capture.simulator   MultiKinectSimulator (render / truth per tick; SimConfig from params,
#                       CameraSpec list from the rig), emits RGB-D frames + ground truth
#   (apps) rgbdflow calibrate-depth / a rig generator: calibration_samples,
#                       write_calibration_csv, default_lab_cameras, rig_json (graphs/rigs/lab5.json)
