# cuda/: GPU variants of the per-pixel stages (added by the top level only when a CUDA toolkit
# is found: RGBDFLOW_HAVE_CUDA). rgbdflow_cuda is the plain library (no framework types):
# DepthPipelineCuda, MarkerMaskCuda, MaskMarkerDetector; rgbdflow-cuda the plugin with
# depth.pipeline_cuda and markers.detect_cuda.
#
# Kernels: sm_90 SASS plus compute_90 PTX (newer GPUs JIT the PTX). --fmad=false and IEEE
# division/sqrt (nvcc's defaults -prec-div=true -prec-sqrt=true, no --use_fast_math) so every
# float expression rounds as the CPU's C++ (-std=c++20, no FP contraction): results are equal
# bit for bit.
if(NOT TARGET rgbdflow_depth_algo OR NOT TARGET rgbdflow_markers_algo)
  message(STATUS "cuda/: needs plugins/depth and plugins/markers in RGBDFLOW_COMPONENTS; skipped")
  return()
endif()

rgbdflow_add_library(rgbdflow_cuda
  SOURCES
    src/kernels.cu
    src/device.cpp
    src/depth_pipeline_cuda.cpp
    src/marker_mask_cuda.cpp
    src/mask_marker_detector.cpp
  PUBLIC_LIBS rgbdflow_depth_algo rgbdflow_markers_algo CUDA::cudart ${OpenCV_LIBS})
set_target_properties(rgbdflow_cuda PROPERTIES
  CUDA_ARCHITECTURES "90-real;90-virtual"
  CUDA_STANDARD 17
  CUDA_STANDARD_REQUIRED ON
  POSITION_INDEPENDENT_CODE ON)
target_compile_options(rgbdflow_cuda PRIVATE
  $<$<COMPILE_LANGUAGE:CUDA>:--fmad=false -prec-div=true -prec-sqrt=true -ftz=false>)
# pixel_kernels.hpp: the per-pixel formulas the CPU depth rows use, compiled here for the device.
target_include_directories(rgbdflow_cuda PRIVATE ${PROJECT_SOURCE_DIR}/plugins/depth/src)

if(TARGET rgbdflow_core)
  rgbdflow_add_plugin(rgbdflow-cuda
    SOURCES src/pipeline_cuda_stage.cpp src/detect_cuda_stage.cpp
    LIBS rgbdflow_cuda spdlog::spdlog fmt::fmt nlohmann_json::nlohmann_json)
  # depth_stage_util.hpp: depth.pipeline's parameter helpers, so the twins' schemas stay equal.
  target_include_directories(rgbdflow-cuda PRIVATE ${PROJECT_SOURCE_DIR}/plugins/depth/src
                                                   ${PROJECT_SOURCE_DIR}/plugins/markers/src)
endif()
