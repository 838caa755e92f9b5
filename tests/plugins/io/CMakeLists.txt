# Tests of the io stages (io.recorder is tested with capture.playback in tests/plugins/capture).
if(TARGET rgbdflow-io)
  set(stage_dir ${PROJECT_SOURCE_DIR}/plugins)
  rgbdflow_add_test(io_csv_stage_test
    SOURCES csv_stage_test.cpp ../capture/test_stage_list.cpp
            ${stage_dir}/capture/src/simulator_stage.cpp ${stage_dir}/io/src/csv_stage.cpp
    LIBS rgbdflow_capture_io rgbdflow_core TBB::tbb fmt::fmt spdlog::spdlog)
endif()
