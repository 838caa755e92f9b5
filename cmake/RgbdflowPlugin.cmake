# rgbdflow_add_plugin(NAME SOURCES ... [LIBS ...] [NO_INSTALL])
#
# Builds a plugin library: a shared module loaded by the rgbdflow registry. Every
# RGBDFLOW_REGISTER_STAGE(...) in SOURCES is exported through Boost.DLL with the SDK's ABI version.
# Used in the source tree and, through find_package(rgbdflow), by out-of-tree plugins:
#
#   find_package(rgbdflow REQUIRED)
#   rgbdflow_add_plugin(my_stages SOURCES my_stage.cpp)
#
# In the source tree the library goes to the build tree's plugins/ folder (searched by default);
# out of tree it goes to the current build folder: point RGBDFLOW_PLUGIN_PATH or --plugin-dir there.
function(rgbdflow_add_plugin name)
  cmake_parse_arguments(A "NO_INSTALL" "" "SOURCES;LIBS" ${ARGN})
  set(export_src "${CMAKE_CURRENT_BINARY_DIR}/${name}_plugin_export.cpp")
  file(GENERATE OUTPUT "${export_src}" CONTENT "#include <rgbdflow/plugin_export.inc>\n")
  add_library(${name} MODULE ${A_SOURCES} "${export_src}")
  if(TARGET rgbdflow::core)
    target_link_libraries(${name} PRIVATE rgbdflow::core Boost::headers ${A_LIBS})
  else()
    target_link_libraries(${name} PRIVATE rgbdflow_core Boost::headers ${A_LIBS})
  endif()
  # Only the libraries the plugin really uses become its dependencies.
  target_link_options(${name} PRIVATE -Wl,--as-needed)
  set_target_properties(${name} PROPERTIES
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    POSITION_INDEPENDENT_CODE ON)
  if(DEFINED RGBDFLOW_PLUGIN_BUILD_DIR)
    set_target_properties(${name} PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${RGBDFLOW_PLUGIN_BUILD_DIR}")
    if(COMMAND rgbdflow_warnings)
      rgbdflow_warnings(${name})
      rgbdflow_fast_math(${name})
    endif()
    if(NOT A_NO_INSTALL)
      install(TARGETS ${name} LIBRARY DESTINATION "${RGBDFLOW_PLUGIN_INSTALL_DIR}")
      # The shipped plugins, for the rgbdflow_runtime target (the CLI and every plugin it loads).
      set_property(GLOBAL APPEND PROPERTY RGBDFLOW_SHIPPED_PLUGINS ${name})
    endif()
  endif()
endfunction()
