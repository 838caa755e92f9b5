# rgbdflow_filters_algo: robust Kalman/H-infinity filter, Kalman filter, constant-velocity model,
# filter replay (paper sec. V; ALGORITHMS.md 4-5). Plain algorithm library, no framework types.
rgbdflow_add_library(rgbdflow_filters_algo
  SOURCES
    src/robust_hinf_filter.cpp
    src/kalman_filter.cpp
    src/motion_model.cpp
    src/filter_replay.cpp
  PUBLIC_LIBS Eigen3::Eigen
  PRIVATE_LIBS nlohmann_json::nlohmann_json)
target_include_directories(rgbdflow_filters_algo PUBLIC ${PROJECT_SOURCE_DIR}/core/include)

# Stage adapters (written later, in this folder): filters.robust_hinf wraps RobustHinfFilter
# (built by make_robust_hinf_params), filters.kalman wraps KalmanFilter, filters.none passes the
# measurement through; the CLI command `rgbdflow filter-replay` calls run_filter_replay.
