# plugins/io: sinks that write what flows through a graph (recordings, CSV).
if(TARGET rgbdflow_core AND TARGET rgbdflow_capture_io)
  rgbdflow_add_plugin(rgbdflow-io
    SOURCES src/recorder_stage.cpp src/csv_stage.cpp
    LIBS rgbdflow_capture_io TBB::tbb fmt::fmt)
endif()
