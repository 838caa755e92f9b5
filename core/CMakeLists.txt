# librgbdflow: message types, the stage SDK, plugin registry, graph loader and validator, executor.
find_path(VALIJSON_INCLUDE_DIR valijson/validator.hpp REQUIRED)

add_library(rgbdflow_core SHARED
  src/error.cpp
  src/executor.cpp
  src/graph.cpp
  src/json_util.cpp
  src/message.cpp
  src/output_file.cpp
  src/registry.cpp
  src/rig.cpp
  src/stage.cpp
  src/stage_runner.cpp)
add_library(rgbdflow::core ALIAS rgbdflow_core)
set_target_properties(rgbdflow_core PROPERTIES OUTPUT_NAME rgbdflow EXPORT_NAME core VERSION ${PROJECT_VERSION} SOVERSION 0
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(rgbdflow_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(rgbdflow_core PRIVATE ${VALIJSON_INCLUDE_DIR})
target_link_libraries(rgbdflow_core
  PUBLIC Eigen3::Eigen opencv_core nlohmann_json::nlohmann_json
  PRIVATE TBB::tbb Boost::filesystem fmt::fmt ${CMAKE_DL_LIBS})
target_compile_features(rgbdflow_core PUBLIC cxx_std_20)
rgbdflow_warnings(rgbdflow_core)

install(TARGETS rgbdflow_core EXPORT rgbdflowTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/rgbdflow DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT rgbdflowTargets NAMESPACE rgbdflow:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rgbdflow)
include(CMakePackageConfigHelpers)
configure_package_config_file("${PROJECT_SOURCE_DIR}/cmake/rgbdflowConfig.cmake.in"
  "${CMAKE_CURRENT_BINARY_DIR}/rgbdflowConfig.cmake" INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rgbdflow)
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/rgbdflowConfigVersion.cmake" COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/rgbdflowConfig.cmake" "${CMAKE_CURRENT_BINARY_DIR}/rgbdflowConfigVersion.cmake"
  "${PROJECT_SOURCE_DIR}/cmake/RgbdflowPlugin.cmake" DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/rgbdflow)
