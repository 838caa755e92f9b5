# plugins/capture: capture stages. The simulator's algorithm library (no framework types) is
# rgbdflow_sim; rgbdflow_capture_io holds the recording formats (rgbdflow, TUM RGB-D, fakenect)
# and the shipped rig files, shared with the io plugin.
rgbdflow_add_library(rgbdflow_sim
  SOURCES src/sim/scene.cpp src/sim/motion.cpp src/sim/simulator.cpp src/sim/lab_layout.cpp
          src/sim/calibration.cpp
  PUBLIC_LIBS Eigen3::Eigen ${OpenCV_LIBS} nlohmann_json::nlohmann_json
  PRIVATE_LIBS TBB::tbb)
target_include_directories(rgbdflow_sim PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

if(TARGET rgbdflow_core)
  rgbdflow_add_library(rgbdflow_capture_io
    SOURCES src/recording.cpp src/tum.cpp src/fakenect_format.cpp src/rig_files.cpp
    PUBLIC_LIBS rgbdflow_core rgbdflow_sim ${OpenCV_LIBS}
    PRIVATE_LIBS rgbdflow_depth_algo fmt::fmt)

  # Writes graphs/rigs/*.json: rgbdflow_write_rigs ${PROJECT_SOURCE_DIR}/graphs/rigs
  add_executable(rgbdflow_write_rigs tools/write_rigs.cpp)
  target_link_libraries(rgbdflow_write_rigs PRIVATE rgbdflow_capture_io)

  # capture.simulator on its own: it needs no image codecs, so a bundle for a bare GPU machine
  # carries it without OpenCV's imgcodecs and their dependencies.
  rgbdflow_add_plugin(rgbdflow-simulator
    SOURCES src/simulator_stage.cpp
    LIBS rgbdflow_sim TBB::tbb fmt::fmt spdlog::spdlog)
  rgbdflow_add_plugin(rgbdflow-capture
    SOURCES src/playback_stage.cpp
    LIBS rgbdflow_capture_io rgbdflow_sim TBB::tbb fmt::fmt spdlog::spdlog)

  # capture.freenect: a separate library, so the other capture stages load without libfreenect.
  if(RGBDFLOW_HAVE_FREENECT)
    rgbdflow_add_plugin(rgbdflow-freenect SOURCES src/freenect_stage.cpp LIBS ${FREENECT_LIBRARY} opencv_core opencv_imgproc fmt::fmt spdlog::spdlog Threads::Threads)
    target_include_directories(rgbdflow-freenect PRIVATE ${FREENECT_INCLUDE_DIR})
  endif()
endif()
