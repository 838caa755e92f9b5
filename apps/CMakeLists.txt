# The rgbdflow command line.
find_package(CLI11 REQUIRED)
add_executable(rgbdflow
  rgbdflow/calibrate_rig_command.cpp
  rgbdflow/main.cpp
  rgbdflow/graph_commands.cpp
  rgbdflow/tool_commands.cpp
  rgbdflow/view_wiring.cpp)
target_link_libraries(rgbdflow PRIVATE rgbdflow_core rgbdflow_filters_algo rgbdflow_depth_algo
  rgbdflow_calib_algo CLI11::CLI11 spdlog::spdlog fmt::fmt)
rgbdflow_warnings(rgbdflow)
install(TARGETS rgbdflow RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
