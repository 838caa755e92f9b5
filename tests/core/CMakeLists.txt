# Core suites: graph validation (one test per rule), the graph builder's phases, executor, registry,
# messages, rig.
set(fixture_dir "${CMAKE_CURRENT_BINARY_DIR}/plugin_fixtures")
function(core_fixture_plugin name stage)
  rgbdflow_add_plugin(${name} SOURCES fixtures/good_plugin.cpp NO_INSTALL)
  set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${fixture_dir}")
  target_compile_definitions(${name} PRIVATE FIXTURE_STAGE_NAME="${stage}" ${ARGN})
endfunction()
core_fixture_plugin(rgbdflow_fixture_a test.fixture_a)
core_fixture_plugin(rgbdflow_fixture_dup test.fixture_a)
core_fixture_plugin(rgbdflow_fixture_wrong_abi test.fixture_wrong_abi RGBDFLOW_PLUGIN_ABI_VERSION=999u)
core_fixture_plugin(rgbdflow_fixture_broken test.fixture_broken FIXTURE_BROKEN_DECLARATION)
add_library(rgbdflow_not_a_plugin MODULE fixtures/not_a_plugin.cpp)
set_target_properties(rgbdflow_not_a_plugin PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${fixture_dir}")

add_library(rgbdflow_test_stages STATIC test_stages.cpp)
target_link_libraries(rgbdflow_test_stages PUBLIC rgbdflow_core GTest::gtest)

rgbdflow_add_test(rgbdflow_core_tests
  SOURCES graph_test.cpp graph_phases_test.cpp executor_test.cpp registry_test.cpp message_test.cpp rig_test.cpp output_file_test.cpp
          hardening_test.cpp
  LIBS rgbdflow_test_stages rgbdflow_core GTest::gmock)
# graph_phases_test.cpp tests the phases of build_graph one by one (core/src/graph_phases.hpp).
target_include_directories(rgbdflow_core_tests PRIVATE "${PROJECT_SOURCE_DIR}/core/src")
target_compile_definitions(rgbdflow_core_tests PRIVATE
  RGBDFLOW_TEST_FIXTURE_DIR="${fixture_dir}" RGBDFLOW_BUILD_PLUGIN_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}")
add_dependencies(rgbdflow_core_tests rgbdflow_fixture_a rgbdflow_fixture_dup rgbdflow_fixture_wrong_abi
                 rgbdflow_fixture_broken rgbdflow_not_a_plugin)
