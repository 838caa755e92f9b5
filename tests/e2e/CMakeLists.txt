# End-to-end tests: the CLI on real graphs, installed package, out-of-tree plugins.
add_test(NAME e2e.out_of_tree_plugin
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree_plugin.sh" "${PROJECT_SOURCE_DIR}" "${CMAKE_BINARY_DIR}")
set_tests_properties(e2e.out_of_tree_plugin PROPERTIES TIMEOUT 600)

rgbdflow_add_test(rgbdflow_e2e_tests SOURCES cli_test.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(rgbdflow_e2e_tests PRIVATE RGBDFLOW_CLI="$<TARGET_FILE:rgbdflow>")
add_dependencies(rgbdflow_e2e_tests rgbdflow)

# rgbdflow calibrate-rig on the simulator: the setup runs the calibration graph once (60 s of five
# cameras); the suite checks the result against the simulator's true camera poses.
if(TARGET rgbdflow-calib)
  set(calib_dir "${CMAKE_CURRENT_BINARY_DIR}/calibrate_rig")
  add_test(NAME e2e.calibrate_rig_setup
    COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/calibrate_rig_setup.sh" "${PROJECT_SOURCE_DIR}"
            "$<TARGET_FILE:rgbdflow>" "${calib_dir}")
  set_tests_properties(e2e.calibrate_rig_setup PROPERTIES FIXTURES_SETUP calibrate_rig TIMEOUT 600)
  rgbdflow_add_test(rgbdflow_e2e_calibrate_rig_tests SOURCES calibrate_rig_test.cpp
    LIBS nlohmann_json::nlohmann_json Eigen3::Eigen
    PROPERTIES FIXTURES_REQUIRED calibrate_rig)
  target_compile_definitions(rgbdflow_e2e_calibrate_rig_tests PRIVATE RGBDFLOW_CLI="$<TARGET_FILE:rgbdflow>"
    RGBDFLOW_CALIBRATE_RIG_DIR="${calib_dir}")
  add_dependencies(rgbdflow_e2e_calibrate_rig_tests rgbdflow)
endif()

# Every repository path named in comments and docs exists (scripts/check-references.sh says what
# it checks), and the checker itself finds broken references on a tree made for the purpose.
add_test(NAME e2e.check_references
  COMMAND bash "${PROJECT_SOURCE_DIR}/scripts/check-references.sh" "${PROJECT_SOURCE_DIR}")
add_test(NAME e2e.check_references_selftest
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/check_references_test.sh")
set_tests_properties(e2e.check_references e2e.check_references_selftest PROPERTIES TIMEOUT 60)

# The distributed rig (scripts/distributed-rig.sh, docs/distributed.md): three processes over
# Cyclone DDS against the single-process five-camera run, on loopback and across two network
# namespaces joined by a veth pair (root and iproute2; SKIP otherwise). Each its own domain id.
if(TARGET rgbdflow-dds)
  foreach(mode_domain loopback:91 netns:92)
    string(REPLACE ":" ";" md ${mode_domain})
    list(GET md 0 mode)
    list(GET md 1 domain)
    add_test(NAME e2e.distributed_rig_${mode}
      COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/distributed_rig_test.sh" ${mode} "${PROJECT_SOURCE_DIR}"
              "$<TARGET_FILE:rgbdflow>" ${domain} "${CMAKE_CURRENT_BINARY_DIR}/distributed_${mode}")
    # LABELS realtime: the edges must keep 30 Hz (scripts/sanitize.sh leaves these out).
    set_tests_properties(e2e.distributed_rig_${mode} PROPERTIES TIMEOUT 180 SKIP_RETURN_CODE 77 LABELS realtime)
  endforeach()
  # An edge killed (SIGKILL) and restarted while the rig runs.
  add_test(NAME e2e.distributed_kill_edge
    COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/distributed_kill_test.sh" "${PROJECT_SOURCE_DIR}"
            "$<TARGET_FILE:rgbdflow>" 93 "${CMAKE_CURRENT_BINARY_DIR}/distributed_kill")
  set_tests_properties(e2e.distributed_kill_edge PROPERTIES TIMEOUT 180 LABELS realtime)
endif()

# Issue 15's hostile inputs and random signals, replayed with the CLI.
rgbdflow_add_test(rgbdflow_e2e_hostile_tests SOURCES hostile_input_test.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(rgbdflow_e2e_hostile_tests PRIVATE RGBDFLOW_CLI="$<TARGET_FILE:rgbdflow>"
  RGBDFLOW_PLUGIN_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
add_dependencies(rgbdflow_e2e_hostile_tests rgbdflow)

# Real Kinect frames (data/tum_fr1_xyz) through the CLI, against the obvious OpenCV pipeline.
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d)
rgbdflow_add_test(rgbdflow_e2e_real_data_tests SOURCES real_data_test.cpp
  LIBS nlohmann_json::nlohmann_json Eigen3::Eigen rgbdflow::core opencv_core opencv_imgproc opencv_imgcodecs
       opencv_calib3d)
target_compile_definitions(rgbdflow_e2e_real_data_tests PRIVATE RGBDFLOW_CLI="$<TARGET_FILE:rgbdflow>")
add_dependencies(rgbdflow_e2e_real_data_tests rgbdflow)
