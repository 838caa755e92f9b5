# End-to-end tests: the CLI on real graphs, installed package, out-of-tree plugins.
add_test(NAME e2e.out_of_tree_plugin
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree_plugin.sh" "${PROJECT_SOURCE_DIR}" "${CMAKE_BINARY_DIR}")
set_tests_properties(e2e.out_of_tree_plugin PROPERTIES TIMEOUT 600)

rgbdflow_add_test(rgbdflow_e2e_tests SOURCES cli_test.cpp LIBS nlohmann_json::nlohmann_json)
target_compile_definitions(rgbdflow_e2e_tests PRIVATE RGBDFLOW_CLI="$<TARGET_FILE:rgbdflow>")
add_dependencies(rgbdflow_e2e_tests rgbdflow)
