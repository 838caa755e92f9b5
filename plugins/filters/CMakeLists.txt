# rgbdflow_filters_algo: robust Kalman/H-infinity filter, Kalman filter, constant-velocity model,
# filter replay (paper sec. V; docs/algorithms.md §4-5). Plain algorithm library, no framework types.
rgbdflow_add_library(rgbdflow_filters_algo
  SOURCES
    src/robust_hinf_filter.cpp
    src/kalman_filter.cpp
    src/motion_model.cpp
    src/filter_replay.cpp
  PUBLIC_LIBS Eigen3::Eigen
  PRIVATE_LIBS nlohmann_json::nlohmann_json rgbdflow::core)  # core: filter replay's JSON reader and atomic output
target_include_directories(rgbdflow_filters_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# rgbdflow_filters_track: one camera's track (initialisation, gating, coasting, noise model,
# output convention) over those filters, and the grid-search tuning; no framework types. The
# stages and the tuning run the same code.
add_library(rgbdflow_filters_track STATIC src/track_filter.cpp src/tuning.cpp)
target_include_directories(rgbdflow_filters_track PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(rgbdflow_filters_track PUBLIC rgbdflow_filters_algo)
rgbdflow_warnings(rgbdflow_filters_track)

# Stage adapters: filters.robust_hinf, filters.kalman, filters.none.
if(TARGET rgbdflow_core)
  rgbdflow_add_plugin(rgbdflow-filters
    SOURCES src/track_stage.cpp src/robust_hinf_stage.cpp src/kalman_stage.cpp src/none_stage.cpp src/tune_stage.cpp
    LIBS rgbdflow_filters_track spdlog::spdlog)
endif()
