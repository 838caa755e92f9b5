# The live view (plugins/view, docs/live-view.md) from outside: an independent Foxglove client
# (@foxglove/ws-protocol), bad input, and a real headless browser (Debian's chromium through
# playwright-core), each against a short simulator run of `rgbdflow run --view`. The npm packages
# come from tests/view/package-lock.json (fixture view.npm_setup: npm ci, skipped when installed).
# Each run is paced in real time (--realtime) and its timing matters, so they run one at a time.
find_program(RGBDFLOW_NODE node)
find_program(RGBDFLOW_NPM npm)
if(TARGET rgbdflow-view AND RGBDFLOW_NODE AND RGBDFLOW_NPM)
  add_test(NAME view.npm_setup COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/npm_setup.sh")
  set_tests_properties(view.npm_setup PROPERTIES FIXTURES_SETUP view_npm TIMEOUT 300)
  foreach(t protocol bad_input browser)
    add_test(NAME view.${t}
      COMMAND "${RGBDFLOW_NODE}" "${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.js" --cli "$<TARGET_FILE:rgbdflow>"
              --source "${PROJECT_SOURCE_DIR}" --out "${CMAKE_CURRENT_BINARY_DIR}/${t}")
    set_tests_properties(view.${t} PROPERTIES FIXTURES_REQUIRED view_npm TIMEOUT 180 RUN_SERIAL TRUE
                                              SKIP_RETURN_CODE 77)
  endforeach()
  # They expect the main job's live rate of poses (LABELS realtime: scripts/sanitize.sh leaves
  # them out, as its build runs several times slower).
  set_tests_properties(view.bad_input view.browser PROPERTIES LABELS realtime)
  # The browser test's screenshot is a test artifact: build/tests/view/browser/live-view.png.
else()
  message(STATUS "  live view tests: skipped (node and npm not found)")
endif()

# The server on its own (an in-process Beast client), and rgbdflow run --view's errors.
if(TARGET rgbdflow-view)
  rgbdflow_add_test(rgbdflow_view_tests SOURCES foxglove_server_test.cpp cli_view_test.cpp
    LIBS rgbdflow_view_server Boost::headers nlohmann_json::nlohmann_json)
  target_compile_definitions(rgbdflow_view_tests PRIVATE RGBDFLOW_CLI="$<TARGET_FILE:rgbdflow>")
  add_dependencies(rgbdflow_view_tests rgbdflow rgbdflow-view)
endif()
