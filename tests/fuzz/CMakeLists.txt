# The fuzz targets of tests/fuzz, built one of two ways:
# - RGBDFLOW_BUILD_FUZZERS (clang only): libFuzzer targets. scripts/fuzz.sh configures a separate
#   build with clang, -fsanitize=fuzzer-no-link,address,undefined and RGBDFLOW_NO_MULTIVERSIONING,
#   builds these and runs each for a while on its seed corpus in tests/fuzz/corpus/<target>.
# - otherwise (every normal build, CI included): the same targets linked with replay_main.cpp,
#   and one test per target, fuzz.replay.<target>, that feeds it every input of its corpus
#   (seeds, and the inputs of findings once fixed): a regression test of what fuzzing found.
function(rgbdflow_add_fuzzer name)
  cmake_parse_arguments(A "" "" "SOURCES;LIBS" ${ARGN})
  if(RGBDFLOW_BUILD_FUZZERS)
    add_executable(${name} ${A_SOURCES})
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${name} ${A_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    add_test(NAME fuzz.replay.${name} COMMAND ${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz.replay.${name} PROPERTIES TIMEOUT 120)
  endif()
  target_link_libraries(${name} PRIVATE ${A_LIBS})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
endfunction()
if(RGBDFLOW_BUILD_FUZZERS AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(WARNING "RGBDFLOW_BUILD_FUZZERS needs clang (libFuzzer); the fuzz targets are skipped")
  return()
endif()
rgbdflow_add_fuzzer(fuzz_rig SOURCES fuzz_rig.cpp LIBS rgbdflow_core)
rgbdflow_add_fuzzer(fuzz_graph SOURCES fuzz_graph.cpp ${PROJECT_SOURCE_DIR}/tests/core/test_stages.cpp
  LIBS rgbdflow_core)
target_include_directories(fuzz_graph PRIVATE ${PROJECT_SOURCE_DIR}/tests/core)
if(TARGET rgbdflow_capture_io)
  rgbdflow_add_fuzzer(fuzz_recording SOURCES fuzz_recording.cpp LIBS rgbdflow_capture_io)
  rgbdflow_add_fuzzer(fuzz_tum SOURCES fuzz_tum.cpp LIBS rgbdflow_capture_io)
endif()
if(TARGET rgbdflow_filters_algo)
  rgbdflow_add_fuzzer(fuzz_filter_replay SOURCES fuzz_filter_replay.cpp LIBS rgbdflow_filters_algo)
endif()
