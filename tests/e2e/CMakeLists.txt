# End-to-end tests: the CLI on real graphs, installed package, out-of-tree plugins.
add_test(NAME e2e.out_of_tree_plugin
  COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/out_of_tree_plugin.sh" "${PROJECT_SOURCE_DIR}" "${CMAKE_BINARY_DIR}")
set_tests_properties(e2e.out_of_tree_plugin PROPERTIES TIMEOUT 600)
