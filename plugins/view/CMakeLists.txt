# plugins/view: view.server, a live view of a running graph: an HTTP + WebSocket server
# (Boost.Beast) that serves the page in web/ and speaks the Foxglove WebSocket protocol
# (docs/live-view.md).

# The page (plain HTML, CSS and JavaScript, no build step) is compiled into the plugin.
set(rgbdflow_view_web index.html view.css view.js)
set(rgbdflow_view_web_deps "")
foreach(f IN LISTS rgbdflow_view_web)
  list(APPEND rgbdflow_view_web_deps "${CMAKE_CURRENT_SOURCE_DIR}/web/${f}")
endforeach()
set(rgbdflow_view_web_cpp "${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp")
add_custom_command(
  OUTPUT "${rgbdflow_view_web_cpp}"
  COMMAND ${CMAKE_COMMAND} -DOUT=${rgbdflow_view_web_cpp} -DWEB_DIR=${CMAKE_CURRENT_SOURCE_DIR}/web
          "-DFILES=${rgbdflow_view_web}" -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  DEPENDS ${rgbdflow_view_web_deps} ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  COMMENT "Embedding the live view's page"
  VERBATIM)

# The server itself (no stage types): the Foxglove protocol over Beast, tested on its own.
rgbdflow_add_library(rgbdflow_view_server
  SOURCES src/foxglove_server.cpp
  PUBLIC_LIBS Boost::headers nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE_LIBS fmt::fmt)

rgbdflow_add_plugin(rgbdflow-view
  SOURCES src/view_stage.cpp "${rgbdflow_view_web_cpp}"
  LIBS rgbdflow_view_server opencv_core opencv_imgproc opencv_imgcodecs spdlog::spdlog fmt::fmt)
target_include_directories(rgbdflow-view PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
