# Evaluation sinks: eval.accuracy (RMS per axis and overall, tracked fraction, per camera and
# fused; paper Tables 3-9) and eval.trajectory (TUM trajectories, CSV, gnuplot plots).
if(TARGET rgbdflow_core)
  rgbdflow_add_plugin(rgbdflow-eval
    SOURCES src/accuracy_stage.cpp src/trajectory_stage.cpp
    LIBS spdlog::spdlog fmt::fmt)
endif()
