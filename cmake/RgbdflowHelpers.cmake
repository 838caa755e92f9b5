# Helpers shared by every component's CMakeLists.txt.

# Adds a component folder (path relative to the current CMakeLists.txt) when it exists and
# RGBDFLOW_COMPONENTS selects it: "all", or a list of folders relative to the project root, where
# a folder selects everything below it and the folders above it.
function(rgbdflow_add_component dir)
  set(full "${CMAKE_CURRENT_SOURCE_DIR}/${dir}")
  if(NOT EXISTS "${full}/CMakeLists.txt")
    return()
  endif()
  if(RGBDFLOW_COMPONENTS STREQUAL "all")
    add_subdirectory(${dir})
    return()
  endif()
  file(RELATIVE_PATH rel "${PROJECT_SOURCE_DIR}" "${full}")
  foreach(c IN LISTS RGBDFLOW_COMPONENTS)
    string(FIND "${rel}/" "${c}/" pos)
    string(FIND "${c}/" "${rel}/" pos2)
    if(pos EQUAL 0 OR pos2 EQUAL 0)
      add_subdirectory(${dir})
      return()
    endif()
  endforeach()
endfunction()

# Warnings for the project's own targets.
function(rgbdflow_warnings target)
  target_compile_options(${target} PRIVATE
    $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wno-unused-parameter
    # GCC 12 reports false -Wrestrict positives inside std::string (GCC bug 105651).
    $<$<CXX_COMPILER_ID:GNU>:-Wno-restrict>>)
endfunction()

# Per-pixel loops vectorise only without trapping math (docs/performance.md); results are
# identical (no -ffast-math).
function(rgbdflow_fast_math target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-fno-trapping-math -fno-math-errno>)
endfunction()

# A plain algorithm library (no framework types): static, position independent.
#   rgbdflow_add_library(NAME SOURCES ... [PUBLIC_LIBS ...] [PRIVATE_LIBS ...])
function(rgbdflow_add_library name)
  cmake_parse_arguments(A "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(${name} STATIC ${A_SOURCES})
  target_include_directories(${name} PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
  target_link_libraries(${name} PUBLIC ${A_PUBLIC_LIBS} PRIVATE ${A_PRIVATE_LIBS})
  rgbdflow_warnings(${name})
  rgbdflow_fast_math(${name})
endfunction()

# A GoogleTest executable registered with CTest.
#   rgbdflow_add_test(NAME SOURCES ... LIBS ... [PROPERTIES test properties ...])
function(rgbdflow_add_test name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS;PROPERTIES" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_LIBS} GTest::gtest GTest::gtest_main)
  # tests/support: what the suites share (the plugin registry of the build tree).
  target_include_directories(${name} PRIVATE "${PROJECT_SOURCE_DIR}/tests/support")
  target_compile_definitions(${name} PRIVATE
    RGBDFLOW_TEST_PLUGIN_DIR="${RGBDFLOW_PLUGIN_BUILD_DIR}"
    RGBDFLOW_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RGBDFLOW_DATA_DIR="${PROJECT_SOURCE_DIR}/data")
  rgbdflow_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600 ${A_PROPERTIES})
endfunction()
