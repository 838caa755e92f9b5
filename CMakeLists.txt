cmake_minimum_required(VERSION 3.25)
project(rgbdflow VERSION 0.1.0 LANGUAGES C CXX)  # C: idlc generates C sources (plugins/dds)

# rgbdflow: a dataflow framework for real-time multi-RGB-D robot tracking.
# Components (core, each plugin family, apps, tests) are separate targets; the optional parts
# (CUDA, libfreenect) are found automatically and reported below. The build never fails because
# an optional part is missing.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CUDA_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

option(RGBDFLOW_WITH_CUDA "Build the CUDA stages when a CUDA toolkit is found" ON)
option(RGBDFLOW_WITH_FREENECT "Build capture.freenect when libfreenect is found" ON)
option(RGBDFLOW_WITH_DDS "Build the dds transport stages when Cyclone DDS and idlc are found" ON)
option(RGBDFLOW_BUILD_TESTS "Build the GoogleTest suites" ON)
option(RGBDFLOW_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(RGBDFLOW_BUILD_FUZZERS "Build the libFuzzer targets of tests/fuzz (clang; see scripts/fuzz.sh)" OFF)
# Developers may build a subset while other parts are in progress, e.g. "plugins/filters".
set(RGBDFLOW_COMPONENTS "all" CACHE STRING "Subset of components to build ('all' or a ;-list of folders)")

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(GNUInstallDirs)
# Installed binaries find librgbdflow next to them (bin/../lib; plugins: lib/rgbdflow/plugins/../..).
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR};$ORIGIN/../..")

include(RgbdflowHelpers)
include(RgbdflowPlugin)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(TBB REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS filesystem)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 QUIET)
find_package(Threads REQUIRED)

# Optional: libfreenect (capture.freenect) ----------------------------------------------------
set(RGBDFLOW_HAVE_FREENECT OFF)
if(RGBDFLOW_WITH_FREENECT)
  find_path(FREENECT_INCLUDE_DIR libfreenect.h PATH_SUFFIXES libfreenect)
  find_library(FREENECT_LIBRARY freenect)
  if(FREENECT_INCLUDE_DIR AND FREENECT_LIBRARY)
    set(RGBDFLOW_HAVE_FREENECT ON)
  endif()
endif()

# Optional: Cyclone DDS (plugins/dds): the C library (cyclonedds-dev) and the idlc compiler
# (cyclonedds-tools), which CycloneDDSConfig's idlc_generate() finds with find_program.
set(RGBDFLOW_HAVE_DDS OFF)
if(RGBDFLOW_WITH_DDS)
  find_package(CycloneDDS 0.10 QUIET CONFIG)
  find_program(RGBDFLOW_IDLC idlc)
  if(CycloneDDS_FOUND AND RGBDFLOW_IDLC AND COMMAND idlc_generate)
    set(RGBDFLOW_HAVE_DDS ON)
  endif()
endif()

# Optional: CUDA (cuda/) -------------------------------------------------------------------------
set(RGBDFLOW_HAVE_CUDA OFF)
if(RGBDFLOW_WITH_CUDA)
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      set(CMAKE_CUDA_ARCHITECTURES 90)   # sm_90 SASS plus compute_90 PTX (see cuda/CMakeLists.txt)
    endif()
    enable_language(CUDA)
    find_package(CUDAToolkit)
    if(CUDAToolkit_FOUND)
      set(RGBDFLOW_HAVE_CUDA ON)
    endif()
  endif()
endif()

message(STATUS "rgbdflow ${PROJECT_VERSION} (${CMAKE_BUILD_TYPE})")
message(STATUS "  libfreenect (capture.freenect): ${RGBDFLOW_HAVE_FREENECT}")
message(STATUS "  CUDA (GPU stages):              ${RGBDFLOW_HAVE_CUDA}")
if(RGBDFLOW_WITH_DDS AND NOT RGBDFLOW_HAVE_DDS)
  message(STATUS "  Cyclone DDS (dds.* stages):     OFF (CycloneDDS config or idlc not found: install "
                 "cyclonedds-dev cyclonedds-tools; the dds plugin is skipped)")
else()
  message(STATUS "  Cyclone DDS (dds.* stages):     ${RGBDFLOW_HAVE_DDS}")
endif()
message(STATUS "  components:                     ${RGBDFLOW_COMPONENTS}")

if(RGBDFLOW_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Every plugin library is written into one folder of the build tree, which the registry searches
# by default.
set(RGBDFLOW_PLUGIN_BUILD_DIR "${CMAKE_BINARY_DIR}/plugins" CACHE INTERNAL "")
set(RGBDFLOW_PLUGIN_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/rgbdflow/plugins")

rgbdflow_add_component(core)
rgbdflow_add_component(plugins/capture)
rgbdflow_add_component(plugins/depth)
rgbdflow_add_component(plugins/markers)
rgbdflow_add_component(plugins/filters)
rgbdflow_add_component(plugins/fusion)
rgbdflow_add_component(plugins/eval)
rgbdflow_add_component(plugins/io)
rgbdflow_add_component(plugins/baseline)
rgbdflow_add_component(plugins/calib)
rgbdflow_add_component(plugins/view)
if(RGBDFLOW_HAVE_DDS)
  rgbdflow_add_component(plugins/dds)
endif()
if(RGBDFLOW_HAVE_CUDA)
  rgbdflow_add_component(cuda)
endif()
rgbdflow_add_component(apps)
# What the main job needs and nothing else (scripts/demo.sh builds only this): the CLI and every
# shipped plugin, without the test suites and benchmarks.
get_property(rgbdflow_shipped_plugins GLOBAL PROPERTY RGBDFLOW_SHIPPED_PLUGINS)
add_custom_target(rgbdflow_runtime)
add_dependencies(rgbdflow_runtime rgbdflow ${rgbdflow_shipped_plugins})
if(RGBDFLOW_BUILD_TESTS)
  rgbdflow_add_component(tests)
endif()
if(RGBDFLOW_BUILD_BENCHMARKS)
  rgbdflow_add_component(bench)
endif()
